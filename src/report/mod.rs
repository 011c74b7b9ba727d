//! What the project shows of its results: pictures of episodes ([`figures`]: animated GIFs,
//! filmstrips, top-down paths), the paper's Fig. 5 charts ([`plots`]) and the results tables
//! written from committed evaluation reports ([`tables`]).

pub mod figures;
pub mod plots;
pub mod tables;
