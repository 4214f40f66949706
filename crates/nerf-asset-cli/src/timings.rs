//! `--timings`: where a whole command's time went, phase by phase, as one line on stderr
//! (read, parse, decode, validate from the loader; then each command's own phases).

use std::time::Duration;

use nerf_asset::format::LoadTimings;

use crate::progress::duration;

/// Named phases in the order they ran; a phase added twice accumulates.
#[derive(Debug, Default)]
pub struct Phases {
    phases: Vec<(&'static str, Duration)>,
}

impl Phases {
    /// The load's phases: `wall` is the whole open, the loader's own phases inside it; the
    /// rest of it is reading the file.
    pub fn load(&mut self, wall: Duration, t: &LoadTimings) {
        self.add("read", wall.saturating_sub(t.total()));
        self.add("parse", t.parse);
        self.add("decode", t.decode);
        self.add("validate", t.validate);
    }

    pub fn add(&mut self, name: &'static str, d: Duration) {
        match self.phases.iter_mut().find(|(n, _)| *n == name) {
            Some((_, sum)) => *sum += d,
            None => self.phases.push((name, d)),
        }
    }

    /// `timings: read 12 ms, parse 40 ms, ... (other 3 ms, total 1.2 s)`.
    pub fn line(&self, total: Duration) -> String {
        let named: Duration = self.phases.iter().map(|(_, d)| *d).sum();
        let parts: Vec<String> = self
            .phases
            .iter()
            .map(|(n, d)| format!("{n} {}", duration(*d)))
            .collect();
        format!(
            "timings: {} (other {}, total {})",
            parts.join(", "),
            duration(total.saturating_sub(named)),
            duration(total)
        )
    }

    pub fn print(&self, total: Duration) {
        eprintln!("{}", self.line(total));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_accumulate_and_the_rest_is_other() {
        let ms = Duration::from_millis;
        let mut p = Phases::default();
        p.load(
            ms(50),
            &LoadTimings {
                parse: ms(10),
                decode: ms(20),
                validate: ms(5),
            },
        );
        p.add("render", ms(100));
        p.add("render", ms(100));
        let line = p.line(ms(300));
        assert!(line.starts_with("timings: read 15"), "{line}");
        assert!(line.contains("render 200"), "{line}");
        assert!(line.contains("other 50 ms"), "{line}");
    }
}
