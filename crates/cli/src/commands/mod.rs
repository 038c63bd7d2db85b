pub mod calibrate;
pub mod demo;
pub mod fit_ellipse;
pub mod profile;
pub mod simulate;
pub mod sor;
