//! Incremental dynamic analysis (the paper's Section 4): peak responses over a grid of
//! configurations (N, e_x, e_y, loading angle) and ground-motion scalings, on one or more
//! records; the response types of Section 4.2; the performance curves of Fig. 15.
//!
//! A study is a list of points in a fixed order ([`Grid`]); [`Study`] runs them in parallel
//! into a directory, where [`store`] appends each finished run to `results.csv` at once, so
//! that a rerun resumes by skipping finished points and shards of a cluster array job merge.
//!
//! ```no_run
//! use ris::study::{Grid, Study};
//! use ris_core::{System, record::builtin};
//!
//! let study = Study::new(Grid::default(), vec![builtin::surrogate()], System::default());
//! let done = study.run(std::path::Path::new("ida-study"), &|_| {})?;
//! println!("{} runs in {:.1} s", done.points_run, done.wall_s);
//! # Ok::<(), ris::Error>(())
//! ```

pub mod figures;
pub mod grid;
pub mod levels;
pub mod performance;
pub mod result;
pub mod run;
pub mod runner;
pub mod store;
pub mod sync;

pub use grid::{ArrayLists, Grid, Point, Shard};
pub use result::{ACCEL_LIMIT_G, PointResult, ResponseType, RunStatus, point_key, record_label};
pub use run::{first_impact_scale, point_system, run_point};
pub use runner::{Merged, Progress, Study, StudyRun, StudySpec, merge_dirs, write_outputs};
