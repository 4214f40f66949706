//! Round trips (.gltf and .glb, random shapes and values), an asset written by hand the way
//! the reference exporter writes it, the reader's field list, robustness against mutated bytes, the full-size asset.

mod exporter_style;
mod fields;
mod full_size;
mod robustness;
mod round_trip;
