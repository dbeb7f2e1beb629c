//! The configs that several test modules run, each small enough for a test.

/// One sensor of 8 rows: UC at two obs dims, PCA online and offline at two comp dims (6 points).
pub const SMALL: &str = r#"
name = "small"
seed = 3
[[sensors]]
obs_dim = 8
[simulation]
train_rounds = 40
test_rounds = 30
steps = 60
[[sweep]]
methods = ["uc"]
obs_dims = [2, 8]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
obs_dims = [8]
comp_dims = [2, 4]
"#;

/// Two sensors of 12 rows, one low-noise and one noisy: UC allocations and an
/// exhaustive budget search.
pub const TWO_SENSORS: &str = r#"
name = "split"
seed = 4
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 12
noise = 1.0
[[sensors]]
obs_dim = 12
noise = 10.0
[simulation]
train_rounds = 100
test_rounds = 400
steps = 100
[[sweep]]
methods = ["uc"]
allocations = [[12, 0], [0, 12], [12, 12]]
[[sweep]]
methods = ["pca"]
budgets = [3, 6]
"#;

/// A small autoencoder sweep: two models, each trained in well under a second.
pub const SMALL_AE: &str = r#"
name = "small_ae"
seed = 5
[[sensors]]
obs_dim = 8
[simulation]
train_rounds = 20
test_rounds = 10
steps = 50
[autoencoder]
hidden = [16]
epochs = 3
[[sweep]]
methods = ["ae"]
modes = ["online", "offline"]
obs_dims = [8]
comp_dims = [2, 4]
"#;

/// A sweep with every kind of unit: UC and PCA points, an exhaustive budget
/// search (best splits marked across shards) and a greedy search.
pub const SHARDED: &str = r#"
name = "sharded"
seed = 6
[[sensors]]
obs_dim = 8
[[sensors]]
obs_dim = 8
noise = 5.0
[simulation]
train_rounds = 40
test_rounds = 40
steps = 50
[[sweep]]
methods = ["uc"]
allocations = [[8, 0], [0, 8], [8, 8]]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
comp_dims = [1, 3]
[[sweep]]
methods = ["pca"]
budgets = [3, 5]
[[sweep]]
methods = ["pca"]
budgets = [2, 4]
search = "greedy"
"#;

/// A sweep of many cheap points, one thread: a few seconds end to end.
pub const MANY: &str = r#"
name = "many"
seed = 8
[[sensors]]
obs_dim = 30
[simulation]
train_rounds = 50
test_rounds = 300
steps = 100
[[sweep]]
methods = ["uc"]
obs_dims = [2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
obs_dims = [10, 20, 30]
comp_dims = [1, 2, 3, 4, 5, 6, 7, 8]
"#;

/// UC, PCA and the task-aware encoder, simulated and predicted.
pub const LINEAR: &str = r#"
name = "linear"
seed = 9
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 12
[simulation]
train_rounds = 200
test_rounds = 400
steps = 100
[[sweep]]
methods = ["uc"]
modes = ["online", "predicted"]
obs_dims = [12]
[[sweep]]
methods = ["pca", "task"]
modes = ["online", "predicted"]
obs_dims = [12]
comp_dims = [1, 2, 3, 4, 5]
"#;

/// One ISAC array node tracked by the EKF: UC, and PCA at k = 1 and 8 online and offline.
pub const ARRAY: &str = r#"
name = "array"
seed = 6
[plant]
q_goal = 1.0
r_goal = 0.01
[filter]
kind = "ekf"
[[sensors]]
kind = "array"
[simulation]
train_rounds = 60
test_rounds = 80
steps = 100
[[sweep]]
methods = ["uc"]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
comp_dims = [1, 8]
"#;
