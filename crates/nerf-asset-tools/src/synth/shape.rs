//! The shapes of a synthetic asset: any hash-grid, MLP and grid shapes the format allows.

use nerf_asset_format::defaults;

use crate::error::ToolsError;

/// Every shape a synthetic asset is built with. Nothing in the builders assumes the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthShape {
    pub levels: usize,
    pub table_size: usize,
    pub features: usize,
    /// `hash_grid_res`, one per level. The analytic builders replace `res[0]` by the
    /// collision-free coarse resolution they choose.
    pub res: Vec<u32>,
    /// Output width of each spatial layer (the last is the spatial output count, >= 4).
    pub spatial_widths: Vec<usize>,
    /// Output width of each vdep layer (the last is the vdep output count, >= 3).
    pub vdep_widths: Vec<usize>,
    pub viewdir_pos_freq: u32,
    pub density_shape: [usize; 3],
    pub distance_shape: [usize; 3],
}

impl SynthShape {
    /// Tiny random-asset shapes for fixtures and fast tests (about 100 KiB as .gltf):
    /// 4 levels x 4096 entries x 2 features, 8 -> 16 -> 8 spatial, 16 -> 16 -> 4 vdep,
    /// 2 direction frequencies, a non-cubic 32 x 30 x 28 density grid and 16 x 15 x 14 distance grid.
    pub fn small() -> SynthShape {
        SynthShape {
            levels: 4,
            table_size: 4096,
            features: 2,
            res: vec![4, 7, 12, 20],
            spatial_widths: vec![16, 8],
            vdep_widths: vec![16, 4],
            viewdir_pos_freq: 2,
            density_shape: [32, 30, 28],
            distance_shape: [16, 15, 14],
        }
    }

    /// The reference exporter's shapes: [8, 524288, 4], res [80 .. 1186], 32 -> 24 -> 16
    /// spatial, 36 -> 24 -> 24 -> 4 vdep, 4 frequencies, 512^3 density, 128^3 distance.
    pub fn full() -> SynthShape {
        SynthShape {
            levels: defaults::HASH_GRID_SHAPE[0],
            table_size: defaults::HASH_GRID_SHAPE[1],
            features: defaults::HASH_GRID_SHAPE[2],
            res: defaults::HASH_GRID_RES.to_vec(),
            spatial_widths: vec![24, 16],
            vdep_widths: vec![24, 24, 4],
            viewdir_pos_freq: defaults::VIEWDIR_POS_FREQ,
            density_shape: defaults::DENSITY_SHAPE,
            distance_shape: defaults::DISTANCE_GRID_SHAPE,
        }
    }

    /// Small shapes for the analytic scenes: 2 levels (the coarse level and one zero level)
    /// x 2^19 entries x 4 features (the table is mostly zeros, so it compresses to a few
    /// tens of KiB; the large table is what lets the default `uniform_hash` mode have a
    /// collision-free level of useful resolution), 64^3 density, 32^3 distance.
    pub fn small_analytic() -> SynthShape {
        SynthShape {
            levels: 2,
            table_size: 1 << 19,
            features: 4,
            res: vec![16, 64],
            spatial_widths: vec![16, 8],
            vdep_widths: vec![16, 16, 4],
            viewdir_pos_freq: 2,
            density_shape: [64, 64, 64],
            distance_shape: [32, 32, 32],
        }
    }

    /// Length of the encoded vector, `levels * features`.
    pub fn encoded_len(&self) -> usize {
        self.levels * self.features
    }

    /// Spatial outputs beyond density and diffuse: the features fed to the vdep MLP.
    pub fn spatial_features(&self) -> usize {
        self.spatial_widths
            .last()
            .copied()
            .unwrap_or(0)
            .saturating_sub(4)
    }

    /// Input width of the vdep MLP: features + 6 per direction frequency.
    pub fn vdep_inputs(&self) -> usize {
        self.spatial_features() + 6 * self.viewdir_pos_freq as usize
    }

    /// Checks that the shapes chain and respect SEMANTICS.md sections 3-6.
    pub fn validate(&self) -> Result<(), ToolsError> {
        let bad = |m: String| Err(ToolsError::Synth(m));
        if self.levels == 0 || self.table_size == 0 || self.features == 0 {
            return bad(format!(
                "hash grid shape [{}, {}, {}] has a zero dimension",
                self.levels, self.table_size, self.features
            ));
        }
        if self.table_size > u32::MAX as usize {
            return bad(format!(
                "table size {} exceeds 2^32 entries",
                self.table_size
            ));
        }
        if self.res.len() != self.levels {
            return bad(format!(
                "{} resolutions given for {} levels",
                self.res.len(),
                self.levels
            ));
        }
        if let Some(r) = self.res.iter().find(|&&r| r == 0 || r > 1 << 24) {
            return bad(format!("resolution {r} outside [1, 2^24]"));
        }
        if !self.encoded_len().is_multiple_of(4) {
            return bad(format!(
                "levels x features = {} is not a multiple of 4",
                self.encoded_len()
            ));
        }
        for (name, widths) in [
            ("spatial", &self.spatial_widths),
            ("vdep", &self.vdep_widths),
        ] {
            if widths.is_empty() || widths.len() > 64 {
                return bad(format!("{name} MLP needs 1 to 64 layers"));
            }
            if let Some(w) = widths.iter().find(|&&w| w == 0 || !w.is_multiple_of(4)) {
                return bad(format!(
                    "{name} layer width {w} is not a positive multiple of 4"
                ));
            }
        }
        if self.spatial_widths.last().copied().unwrap_or(0) < 4 {
            return bad("the spatial MLP must output at least 4 values".into());
        }
        if self.vdep_widths.last().copied().unwrap_or(0) < 3 {
            return bad("the vdep MLP must output at least 3 values".into());
        }
        if self.viewdir_pos_freq > 64 {
            return bad("viewdir_pos_freq must be at most 64".into());
        }
        if self.vdep_inputs() == 0 || !self.vdep_inputs().is_multiple_of(4) {
            return bad(format!(
                "vdep input width {} (features + 6 x viewdir_pos_freq) is not a positive multiple of 4",
                self.vdep_inputs()
            ));
        }
        for (name, s) in [
            ("density", self.density_shape),
            ("distance", self.distance_shape),
        ] {
            if s.contains(&0) {
                return bad(format!("{name} grid shape {s:?} has a zero dimension"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_chain() {
        for s in [
            SynthShape::small(),
            SynthShape::full(),
            SynthShape::small_analytic(),
        ] {
            s.validate().unwrap();
        }
        assert_eq!(SynthShape::full().vdep_inputs(), 36);
        let mut s = SynthShape::small();
        s.spatial_widths = vec![16, 6];
        assert!(s.validate().is_err());
    }
}
