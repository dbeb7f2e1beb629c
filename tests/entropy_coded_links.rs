//! Entropy-coded quantised links (`[link] coding = "entropy"`): the rows
//! are the fixed-rate rows plus the coded streams' length, every stream
//! decodes to the symbols sent, and the length is what the quantiser's
//! training distribution predicts.

use crate::util::*;

/// Fig. 3's sensor at obs 20, UC, PCA and the task encoder, quantised with
/// dither at three rates over a range no component overloads.
const CODED: &str = r#"
    [[sensors]]
    obs_dim = 20
    [simulation]
    train_rounds = 200
    test_rounds = 300
    steps = 100
    [link]
    quantizer = "dithered"
    range = 8.0
    coding = "entropy"
    [sweep]
    methods = ["uc", "pca", "task"]
    modes = ["online", "offline"]
    comp_dims = [4]
    bits = [2, 4, 8]
"#;

/// The information a dithered uniform quantiser of step `step` (in
/// standard deviations) sends about a standard normal, per symbol, when
/// coded with its exact model: between the Gaussian capacity
/// ½ log2(1 + 12 / step²) and it plus the space-filling loss of 0.254 bits.
fn capacity(step: f64) -> f64 {
    0.5 * (1.0 + 12.0 / (step * step)).log2()
}

#[test]
fn coded_links_keep_their_rows_and_send_what_the_model_predicts() {
    let d = Dir::new();
    d.create("coded.toml", CODED);
    d.create("fixed.toml", CODED.replace("coding = \"entropy\"", ""));
    d.isac(&["run", "coded.toml", "--out", "o", "-q"]).ok();
    d.isac(&["run", "fixed.toml", "--out", "o", "-q"]).ok();
    let (coded, fixed) = (d.csv("o/coded.csv"), d.csv("o/fixed.csv"));
    assert_eq!(coded.len(), fixed.len());
    let mut quantised = 0;
    for (c, f) in coded.iter().zip(&fixed) {
        let what = format!("{} {} {} bits", c["method"], c["mode"], c["bits"]);
        for (key, value) in f {
            let coded_only = ["coded_bits_per_step", "bound_bits_per_step"];
            if !["experiment", "seconds", "point_id", "check"].contains(&key.as_str())
                && !coded_only.contains(&key.as_str())
            {
                assert_eq!(&c[key], value, "{what}: {key}");
            }
        }
        assert_eq!(f["coded_bits_per_step"], "", "{what}");
        assert_eq!(
            f["bound_bits_per_step"], "",
            "{what}: a bound only where the symbols are coded"
        );
        if c["bits"].is_empty() {
            // The uncompressed reference sends real numbers: nothing coded.
            assert_eq!(c["coded_bits_per_step"], "", "{what}");
            continue;
        }
        quantised += 1;
        let bits: f64 = c["bits"].parse().unwrap();
        let (fixed_rate, got) = (num(c, "bits_per_step"), num(c, "coded_bits_per_step"));
        let components = if c["method"] == "uc" { 20.0 } else { 4.0 };
        assert_eq!(fixed_rate, components * bits, "{what}");
        // Each component's step is 2 x 8 sd / 2^bits; at 2 bits (4 sd) the
        // range holds nearly every value, so the bound holds there too. The
        // model is the training spread, the rounds the test rounds', and each
        // round's stream is sealed (at most 32 bits in 100 steps).
        let step = 16.0 / f64::from(1u32 << bits as u32);
        let (lo, hi) = (
            components * capacity(step),
            components * (capacity(step) + 0.254) + 0.32,
        );
        assert!(
            got > lo - 0.05 * components && got < hi + 0.05 * components,
            "{what}: {got} coded bits per step, the model gives {lo}..{hi}"
        );
        assert!(got < fixed_rate, "{what}: {got} coded against {fixed_rate} fixed");
        // The bound at the cost the row reaches, where it is above the
        // unquantised loop's (online: offline rows run that loop): no
        // scheme codes below it.
        let bounded = c["mode"] == "online" && {
            let ratio = cost_ratio_reached(c);
            ratio > 1.0 && ratio <= 10.0
        };
        if bounded {
            let bound = num(c, "bound_bits_per_step");
            assert!(
                bound > 0.0 && bound < got,
                "{what}: {got} coded against the bound {bound}"
            );
        }
    }
    assert_eq!(
        quantised, 15,
        "UC online, PCA and task online and offline, at three rates"
    );
}

#[test]
fn bad_coding_input_is_a_one_line_error_naming_the_key() {
    let d = Dir::new();
    d.create("out/coding.csv", "precious");
    let base = "[[sensors]]\nobs_dim = 4\n[simulation]\ntrain_rounds = 10\ntest_rounds = 10\nsteps = 20\n";
    let sweep = "[sweep]\nmethods = [\"uc\"]\nmodes = [\"online\"]\ncomp_dims = [4]\nbits = [4]\n";
    let link = |keys: &str| format!("{base}[link]\nquantizer = \"dithered\"\n{keys}\n{sweep}");
    let cases = vec![
        (
            "coding an unquantised link",
            format!("{base}[link]\ncoding = \"entropy\"\n[sweep]\nmethods = [\"uc\"]\nmodes = [\"online\"]\n"),
            "link.coding",
        ),
        ("an unknown coding", link("coding = \"huffman\""), "link.coding"),
        (
            "coding a lossy link",
            link("coding = \"entropy\"\nloss = 0.1"),
            "link.coding",
        ),
        (
            "coding a triggered link",
            link("coding = \"entropy\"\ntrigger = { kind = \"innovation\", threshold = 1.0 }"),
            "link.coding",
        ),
        (
            "coding over swept losses",
            format!("{}losses = [0.1]\n", link("coding = \"entropy\"")),
            "link.coding",
        ),
    ];
    assert_refused(&d, "coding", cases);
}
