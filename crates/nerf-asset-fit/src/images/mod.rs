//! Creating assets from posed images (`transforms.json`): the image set in memory
//! ([`data`]), SEMANTICS.md section 9's march and compositing with its backward ([`march`]),
//! the occupancy grid that skips empty space ([`occupancy`]) and the training loop with
//! export ([`fit`]). The asset frame is the dataset's world frame (identity node).

pub mod data;
pub mod fit;
pub mod march;
pub mod occupancy;

pub use data::{Background, BoxSource, ImageSet};
pub use fit::{
    fit_images, train_images, ImagesControl, ImagesOptions, ImagesProgress, ImagesReport,
};

#[cfg(test)]
mod tests;
