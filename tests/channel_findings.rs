//! The lossy, late and event-triggered links' findings as they hold in the
//! committed results (docs/lossy-links.md, "What the committed results
//! measure").

use crate::util::*;

/// The online row of `rows` with `method`, `comp_dims` and channel column
/// `key` equal to `value` (`""`: an ideal link).
fn channel_row<'r>(rows: &'r [Row], method: &str, comp: &str, key: &str, value: &str) -> &'r Row {
    rows.iter()
        .find(|r| r["method"] == method && r["mode"] == "online" && r["comp_dims"] == comp && r[key] == value)
        .unwrap_or_else(|| panic!("no online {method} k = {comp} at {key} = `{value}`"))
}

#[test]
fn loss_keeps_the_ranking_of_compressors_and_bursts_cost_more_than_independent_losses() {
    // docs/lossy-links.md, "What the committed results measure".
    let lossy = committed("lossy");
    let bursty = committed("lossy_bursty");
    let l3 = |m: &str, k: &str, loss: &str| num(channel_row(&lossy, m, k, "loss", loss), "lqr_cost");
    for loss in ["", "0.1", "0.2", "0.3", "0.4", "0.5"] {
        // The task-aware encoder beats the autoencoder at every k and loss;
        // at k = N_x = 4 it and PCA are the uncompressed loop.
        for k in ["2", "3", "4"] {
            assert!(l3("task", k, loss) < l3("ae", k, loss), "k = {k}, loss `{loss}`");
        }
        for m in ["task", "pca"] {
            assert!(
                (l3(m, "4", loss) / l3("uc", "20", loss) - 1.0).abs() < 1e-3,
                "{m} k = 4, loss `{loss}`"
            );
        }
        // The linear schemes' costs grow with the loss.
        if !loss.is_empty() {
            assert!(l3("uc", "20", loss) > l3("uc", "20", ""), "loss `{loss}`");
        }
    }
    // The autoencoder at k = 2 loses its stability from loss 0.2 on: its
    // mean is a few rounds' blow-up, its median stays near the others'.
    for loss in ["0.2", "0.3", "0.4", "0.5"] {
        let r = channel_row(&lossy, "ae", "2", "loss", loss);
        assert!(num(r, "lqr_cost") > 3.0 * num(r, "lqr_cost_median"), "loss {loss}");
    }
    // At a mean loss of 0.2, bursts cost the uncompressed loop several
    // times what independent losses do.
    let ideal = l3("uc", "20", "");
    let burst = num(channel_row(&bursty, "uc", "20", "delay", "0"), "lqr_cost");
    assert!(
        burst - ideal > 3.0 * (l3("uc", "20", "0.2") - ideal),
        "{burst} against {ideal}"
    );
}

#[test]
fn a_late_packet_costs_more_each_step_and_an_unreliable_good_sensor_moves_the_task_split() {
    let delay = committed("lossy_delay");
    let l3 = |d: &str| num(channel_row(&delay, "uc", "20", "delay", d), "lqr_cost");
    // Each step of delay costs more than the one before, one step more
    // than a loss of 0.4.
    let steps = [l3(""), l3("1"), l3("2"), l3("3")];
    for w in steps.windows(3) {
        assert!(w[2] - w[1] > w[1] - w[0] && w[1] > w[0], "{steps:?}");
    }
    let lossy = committed("lossy");
    assert!(l3("1") > num(channel_row(&lossy, "uc", "20", "loss", "0.4"), "lqr_cost"));
    // Two sensors, budget 6: the task encoder's best split by L3 moves a
    // dimension to the noisy, reliable sensor as the good one's link loses
    // more; PCA's does not move.
    let best = |name: &str, m: &str| -> String {
        committed(name)
            .iter()
            .find(|r| r["method"] == m && r["best"].contains("lqr_cost@6"))
            .map(|r| r["comp_dims"].clone())
            .unwrap_or_else(|| panic!("{name}: no best {m} split"))
    };
    assert_eq!(
        ["lossy_split_0", "lossy_split_30", "lossy_split_60"].map(|n| best(n, "task")),
        ["4;2", "4;2", "3;3"]
    );
    assert_eq!(
        ["lossy_split_0", "lossy_split_30", "lossy_split_60"].map(|n| best(n, "pca")),
        ["4;2", "4;2", "4;2"]
    );
}

#[test]
fn event_triggered_sending_wins_below_the_rate_periodic_sending_needs_to_hold_the_loop() {
    // docs/lossy-links.md, "Event-triggered against periodic sending".
    let rows = committed("lossy_trigger");
    let l3 = |m: &str, k: &str, d: &str| num(channel_row(&rows, m, k, "threshold", d), "lqr_cost");
    let tx = |m: &str, k: &str, d: &str| num(channel_row(&rows, m, k, "threshold", d), "tx_rate");
    // The task encoder at k = 3, triggered at 1: under one dim per step,
    // within a fifth of the uncompressed loop (= task at k = 4), far below
    // one dim sent every step.
    assert!(3.0 * tx("task", "3", "1") < 1.0);
    assert!(l3("task", "3", "1") < 1.2 * l3("task", "4", ""));
    assert!(l3("task", "3", "1") * 10.0 < l3("task", "1", "").min(l3("pca", "1", "")));
    // Two dims every step beat every triggered scheme sending three or fewer.
    let periodic = l3("task", "2", "");
    for r in rows.iter().filter(|r| !r["threshold"].is_empty()) {
        let dims = num(r, "comp_dims") * num(r, "tx_rate");
        if dims <= 3.0 {
            assert!(
                num(r, "lqr_cost") > periodic,
                "{} k = {} at {}",
                r["method"],
                r["comp_dims"],
                r["threshold"]
            );
        }
    }
    // The autoencoder's innovations cross the threshold more often.
    assert!(tx("ae", "4", "1") > 1.5 * tx("task", "4", "1"));
}

#[test]
fn a_second_sensor_is_worth_more_behind_lossy_links() {
    // docs/lossy-links.md, "Two sensors behind lossy links".
    let rows = committed("lossy_two");
    let l3 = |m: &str, k: &str, loss: &str, delay: &str| {
        num(
            rows.iter()
                .find(|r| r["method"] == m && r["comp_dims"] == k && r["loss"] == loss && r["delay"] == delay)
                .unwrap_or_else(|| panic!("no {m} {k} at loss `{loss}` delay `{delay}`")),
            "lqr_cost",
        )
    };
    let gain = |loss: &str, delay: &str| l3("uc", "20;0", loss, delay) - l3("uc", "20;20", loss, delay);
    assert!(
        gain("0.5", "0") > 3.0 * gain("", ""),
        "{} against {}",
        gain("0.5", "0"),
        gain("", "")
    );
    assert!(gain("0", "3") < 2.0 * gain("", ""), "delay 3: {}", gain("0", "3"));
    for (loss, delay) in [
        ("", ""),
        ("0.1", "0"),
        ("0.2", "0"),
        ("0.3", "0"),
        ("0.4", "0"),
        ("0.5", "0"),
    ] {
        let (task, both) = (l3("task", "4;2", loss, delay), l3("uc", "20;20", loss, delay));
        assert!(
            (task - both).abs() < 0.1,
            "loss `{loss}`: task {task} against UC {both}"
        );
    }
}

/// The paired difference `a - b` of L3 in `log` (a line of
/// results/logs/paired/paired_across.py's output): mean and standard error.
fn paired(log: &str, a: &str, b: &str) -> (f64, f64) {
    let line = log
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{a} - {b} ")) && l.contains("lqr_cost:"))
        .unwrap_or_else(|| panic!("no pair {a} - {b}"));
    let after = line.split("lqr_cost:").nth(1).unwrap_or_else(|| panic!("{line}"));
    let diff = after.split(": ").nth(1).unwrap_or_else(|| panic!("{line}"));
    let mean: f64 = diff
        .split_whitespace()
        .next()
        .unwrap()
        .trim_start_matches('+')
        .parse()
        .unwrap();
    let se: f64 = diff
        .split("+- ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    (mean, se)
}

#[test]
fn on_two_sensors_loss_keeps_the_ranking_and_costs_the_autoencoder_most() {
    // docs/lossy-links.md, "Two sensors behind lossy links": the task
    // encoder, then PCA, then the autoencoder at every channel; the
    // autoencoder's 2 + 2 unstable from loss 0.3 and behind any delay, 3 + 3
    // its best split; the channel's paired cost larger for the autoencoder
    // than for the task encoder at every channel, and its gap to the task
    // encoder at the same split growing with loss and delay.
    let rows = committed("lossy_two");
    let row = |m: &str, k: &str, loss: &str, delay: &str| {
        rows.iter()
            .find(|r| r["method"] == m && r["comp_dims"] == k && r["loss"] == loss && r["delay"] == delay)
            .unwrap_or_else(|| panic!("no {m} {k} at loss `{loss}` delay `{delay}`"))
    };
    let l3 = |m: &str, k: &str, loss: &str, delay: &str| num(row(m, k, loss, delay), "lqr_cost");
    let channels = [("", ""), ("0.2", "0"), ("0.5", "0"), ("0", "1"), ("0", "3")];
    for (loss, delay) in channels {
        let (task, pca) = (l3("task", "4;2", loss, delay), l3("pca", "4;2", loss, delay));
        let ae: Vec<f64> = ["3;3", "4;4", "4;2"].iter().map(|k| l3("ae", k, loss, delay)).collect();
        assert!(
            task < pca && pca < ae[0],
            "loss `{loss}` delay `{delay}`: {task} {pca} {ae:?}"
        );
        assert!(ae[0] < ae[1] && ae[0] < ae[2], "loss `{loss}` delay `{delay}`: {ae:?}");
    }
    for (loss, delay) in [
        ("0.3", "0"),
        ("0.4", "0"),
        ("0.5", "0"),
        ("0", "1"),
        ("0", "2"),
        ("0", "3"),
    ] {
        let r = row("ae", "2;2", loss, delay);
        assert!(
            num(r, "lqr_cost") > 2.0 * num(r, "lqr_cost_median"),
            "ae 2;2 at loss `{loss}` delay `{delay}`: a heavy tail"
        );
    }
    let log = std::fs::read_to_string(Dir::repo().join("results/logs/lossy/paired-lossy-two-epyc-zen4.log")).unwrap();
    for channel in ["0.2:0", "0.5:0", "0:1", "0:3"] {
        let cost = |s: &str| paired(&log, &format!("{s}::{channel}"), &format!("{s}:::"));
        let (task, ae) = (cost("task:4;2"), cost("ae:4;2"));
        assert!(
            ae.0 - task.0 > 2.0 * (ae.1 + task.1),
            "{channel}: {ae:?} against {task:?}"
        );
    }
    let gap = |c: &str| paired(&log, &format!("ae:4;2::{c}"), &format!("task:4;2::{c}")).0;
    assert!(gap(":") < gap("0.2:0") && gap("0.2:0") < gap("0.5:0"));
    assert!(gap(":") < gap("0:1") && gap("0:1") < gap("0:3"));
}

#[test]
fn in_bits_event_triggered_sending_wins_below_four_bits_per_step() {
    // docs/lossy-links.md, "In bits": the least L3 at each budget of
    // average bits per step, periodic (bits.csv) against triggered.
    let periodic: Vec<(f64, f64)> = committed("bits")
        .iter()
        .filter(|r| r["mode"] == "online" && ["uc", "pca", "task"].contains(&r["method"].as_str()))
        .map(|r| (num(r, "bits_per_step"), num(r, "lqr_cost")))
        .collect();
    let triggered: Vec<(f64, f64)> = committed("lossy_trigger_bits")
        .iter()
        .map(|r| (num(r, "bits_per_step") * num(r, "tx_rate"), num(r, "lqr_cost")))
        .collect();
    let best = |rows: &[(f64, f64)], budget: f64| {
        rows.iter()
            .filter(|(b, _)| *b <= budget)
            .map(|(_, l3)| *l3)
            .fold(f64::INFINITY, f64::min)
    };
    for budget in [2.0, 3.0] {
        assert!(
            best(&triggered, budget) < best(&periodic, budget),
            "{budget} bits per step"
        );
    }
    for budget in [4.0, 8.0, 12.0] {
        assert!(
            best(&periodic, budget) < best(&triggered, budget),
            "{budget} bits per step"
        );
    }
}
