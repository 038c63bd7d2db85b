pub mod calibrate;
pub mod demo;
pub mod fit_ellipse;
pub mod ortho;
pub mod profile;
pub mod reconstruct;
pub mod simulate;
pub mod sor;
