use thiserror::Error;

/// Errors of the reconstruction; each names the image and pixel.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReconError {
    /// A pixel's ray misses the profile.
    #[error("image {image}: the ray of sensor pixel {pixel} misses the profile (is the sensor inside it?)")]
    RayMisses {
        /// image id
        image: String,
        /// the pixel (row)
        pixel: u32,
    },
    /// Writing a cloud failed.
    #[error(transparent)]
    Cloud(#[from] tunnelrecon_cloud::CloudError),
    /// Reading or writing a raster failed.
    #[error(transparent)]
    Raster(#[from] tunnelrecon_raster::RasterError),
    /// Inconsistent inputs.
    #[error("{0}")]
    Invalid(String),
}
