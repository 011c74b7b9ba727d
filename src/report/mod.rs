//! What the project shows of its results: pictures of episodes ([`figures`]: animated GIFs,
//! filmstrips, top-down paths), the logs of training runs ([`runs`]), the paper's Fig. 5 charts
//! ([`plots`]), the tables of runs as they stand ([`summary`]) and the results tables written
//! from committed evaluation reports ([`tables`]).

pub mod figures;
pub mod plots;
pub mod runs;
pub mod summary;
pub mod tables;
