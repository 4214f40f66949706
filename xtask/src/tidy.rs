//! `cargo xtask tidy`: the crate layering of ARCHITECTURE.md, held by a test (rust-analyzer's
//! "tidy" tests). Every workspace crate's manifest is read through `cargo metadata --no-deps`
//! (so `workspace = true`, renames and target-specific tables are already resolved) and checked
//! against [`RULES`]; the same check runs as the `#[test]` `workspace_layering` below, so
//! `cargo test --workspace` fails when the layering breaks.
//!
//! ```text
//! format <- core <- {cpu, wgpu} <- facade (nerf-asset) <- {tools, web, view} <- fit <- {cli, py}
//! ```
//!
//! Below every layer sit base crates (the publish API): any crate may name them, and they
//! name no workspace crate.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fmt;
use std::path::Path;
use std::process::{Command, ExitCode};

use anyhow::{bail, Context, Result};

#[derive(clap::Args)]
pub struct Args {}

/// Which table of a manifest names a dependency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum DepKind {
    Normal,
    Dev,
    Build,
}

impl fmt::Display for DepKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DepKind::Normal => "dependency",
            DepKind::Dev => "dev-dependency",
            DepKind::Build => "build-dependency",
        })
    }
}

/// One dependency as the manifest names it: the package name (never the `rename`), so that
/// `gpu = { package = "wgpu" }` is still `wgpu`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dep {
    pub name: String,
    pub kind: DepKind,
}

/// What the check needs of one crate's Cargo.toml.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Manifest {
    pub name: String,
    pub deps: Vec<Dep>,
}

/// Where a crate sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Below every layer: names no workspace crate (not even the testkit), and any crate
    /// may name it (the one publish API, used from the format's writer up).
    Base,
    /// A library or front end at this height: it may name only workspace crates strictly
    /// lower, so crates of one height (cpu and wgpu) never name each other.
    Layer(u8),
    /// Tests and automation: may name anything; no layered crate may name them.
    DevOnly,
    /// Test-only helpers: may name anything, and a layered crate may name it as a
    /// dev-dependency only while nothing it pulls in (through workspace crates) sits at or
    /// above that crate.
    Testkit,
}

/// One row of the layering table.
struct Rule {
    krate: &'static str,
    role: Role,
    /// Crates (workspace or external) this crate must not name directly even where its height
    /// would allow it, and why.
    forbidden: &'static [&'static str],
    /// Documented exceptions to `forbidden`: (crate, reason).
    allowed: &'static [(&'static str, &'static str)],
    /// The reason for `forbidden`, quoted in the failure message.
    why: &'static str,
}

/// The backends and the GPU API: a front end reaches them only through the facade.
const FRONT_END_FORBIDDEN: &[&str] = &["nerf-asset-cpu", "nerf-asset-wgpu", "wgpu"];
const FRONT_END_WHY: &str = "front ends use the engine in the facade (nerf-asset) and never \
    name a backend crate or wgpu directly (ARCHITECTURE.md, front ends on one engine)";
/// `anyhow` lives in the CLI and xtask only; libraries have one `thiserror` enum each.
const LIBRARY_WHY: &str = "libraries have one thiserror enum each; anyhow lives in the CLI \
    and xtask only (ARCHITECTURE.md, errors)";
/// Below the backends, nothing knows of the GPU; the CPU backend never depends on the GPU one.
const NO_GPU_WHY: &str = "format and core know nothing of backends and the CPU backend never \
    depends on the GPU one, so none of them names wgpu (ARCHITECTURE.md, avoid); \
    anyhow lives in the CLI and xtask only";

/// The layering table. A workspace crate without a row fails the check, so that adding a
/// crate means deciding its place here.
const RULES: &[Rule] = &[
    // The one publish API (atomic, no-clobber writes): below the format, whose writer uses it.
    Rule {
        krate: "nerf-asset-publish",
        role: Role::Base,
        forbidden: &["wgpu", "anyhow"],
        allowed: &[],
        why: NO_GPU_WHY,
    },
    // The container and schema: the bottom, knows nothing of inference or backends.
    Rule {
        krate: "nerf-asset-format",
        role: Role::Layer(0),
        forbidden: &["wgpu", "anyhow"],
        allowed: &[],
        why: NO_GPU_WHY,
    },
    // Conventions, prepared model and the Backend trait: on format only.
    Rule {
        krate: "nerf-asset-core",
        role: Role::Layer(1),
        forbidden: &["wgpu", "anyhow"],
        allowed: &[],
        why: NO_GPU_WHY,
    },
    // The CPU reference backend: on core and format; never on the GPU backend (same height).
    Rule {
        krate: "nerf-asset-cpu",
        role: Role::Layer(2),
        forbidden: &["wgpu", "anyhow"],
        allowed: &[],
        why: NO_GPU_WHY,
    },
    // The GPU backend: the one library that names wgpu; never on the CPU backend (same height).
    Rule {
        krate: "nerf-asset-wgpu",
        role: Role::Layer(2),
        forbidden: &["anyhow"],
        allowed: &[],
        why: LIBRARY_WHY,
    },
    // The facade and engine: the only door to the backends for everything above it.
    Rule {
        krate: "nerf-asset",
        role: Role::Layer(3),
        forbidden: &["anyhow"],
        allowed: &[],
        why: LIBRARY_WHY,
    },
    // Synthetic assets, bake, calibrate, reports: shared by the front ends and xtask.
    Rule {
        krate: "nerf-asset-tools",
        role: Role::Layer(4),
        forbidden: &["anyhow"],
        allowed: &[],
        why: LIBRARY_WHY,
    },
    // The trainer: creates assets, baking their grids with the tools' bake and checking itself
    // with the engine's render, so one height above the tools (ARCHITECTURE.md puts it beside
    // them; it needs the bake, and crates of one height may not name each other).
    Rule {
        krate: "nerf-asset-fit",
        role: Role::Layer(5),
        forbidden: &["anyhow"],
        allowed: &[],
        why: LIBRARY_WHY,
    },
    // The `nerf-asset` binary: arguments, files and messages on the facade, tools and fit.
    Rule {
        krate: "nerf-asset-cli",
        role: Role::Layer(6),
        forbidden: FRONT_END_FORBIDDEN,
        allowed: &[],
        why: FRONT_END_WHY,
    },
    // The browser front end: `nerf-asset serve`'s HTTP server and the embedded page. A front
    // end on the facade, one height below the CLI, which runs it as `serve`.
    Rule {
        krate: "nerf-asset-web",
        role: Role::Layer(4),
        forbidden: FRONT_END_FORBIDDEN,
        allowed: &[],
        why: FRONT_END_WHY,
    },
    // The interactive viewer: a front end whose window surface is wgpu's, one height below
    // the CLI, which runs it as `view`.
    Rule {
        krate: "nerf-asset-view",
        role: Role::Layer(4),
        forbidden: FRONT_END_FORBIDDEN,
        allowed: &[(
            "wgpu",
            "the viewer's window surface (winit + wgpu surface + egui) is wgpu's own \
             (ARCHITECTURE.md, front ends on one engine)",
        )],
        why: FRONT_END_WHY,
    },
    // The Python bindings: a front end like the CLI.
    Rule {
        krate: "nerf-asset-py",
        role: Role::Layer(6),
        forbidden: FRONT_END_FORBIDDEN,
        allowed: &[],
        why: FRONT_END_WHY,
    },
    // The conformance and differential suites: test every backend directly.
    Rule {
        krate: "nerf-asset-tests",
        role: Role::DevOnly,
        forbidden: &[],
        allowed: &[],
        why: "",
    },
    // Project automation.
    Rule {
        krate: "xtask",
        role: Role::DevOnly,
        forbidden: &[],
        allowed: &[],
        why: "",
    },
    // cargo-fuzz targets (their own workspace, so not read by the check; listed for the record).
    Rule {
        krate: "nerf-asset-fuzz",
        role: Role::DevOnly,
        forbidden: &[],
        allowed: &[],
        why: "",
    },
    // Test-only helpers (publish = false) that library crates may dev-depend on.
    Rule {
        krate: "nerf-asset-testkit",
        role: Role::Testkit,
        forbidden: &[],
        allowed: &[],
        why: "",
    },
];

/// Violations the workspace has today, on purpose and with an owner. The list must be exact:
/// the check also fails when one of these no longer occurs, so the entry is deleted with the fix.
const KNOWN_VIOLATIONS: &[(&str, &str, DepKind)] = &[];

/// One broken rule: `krate` names `dep` (or, with no `dep`, the crate itself has no row).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    pub krate: String,
    pub dep: Option<(String, DepKind)>,
    pub rule: String,
}

impl Violation {
    fn key(&self) -> Option<(&str, &str, DepKind)> {
        self.dep
            .as_ref()
            .map(|(d, k)| (self.krate.as_str(), d.as_str(), *k))
    }
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.dep {
            Some((dep, kind)) => write!(f, "{} names {dep} ({kind}): {}", self.krate, self.rule),
            None => write!(f, "{}: {}", self.krate, self.rule),
        }
    }
}

fn rule(name: &str) -> Option<&'static Rule> {
    RULES.iter().find(|r| r.krate == name)
}

fn height_name(role: Role) -> String {
    match role {
        Role::Base => "base".to_string(),
        Role::Layer(h) => format!("height {h}"),
        Role::DevOnly => "dev-only".to_string(),
        Role::Testkit => "testkit".to_string(),
    }
}

/// The layering verdict on one edge `from -> to` between workspace crates, from a layered
/// crate at height `from_height`; `None` when allowed.
fn layer_edge(from: &str, from_height: u8, to: &str) -> Option<String> {
    let target = rule(to)?;
    match target.role {
        Role::Base => None,
        Role::Layer(h) if h < from_height => None,
        Role::Layer(h) if h == from_height => Some(format!(
            "{from} and {to} are both at height {h} of the layering, and crates of one height \
             never depend on each other (cpu and wgpu, including dev-dependencies)"
        )),
        Role::Layer(h) => Some(format!(
            "{to} (height {h}) sits above {from} (height {from_height}); a crate depends only \
             on crates below it: format <- core <- {{cpu, wgpu}} <- facade <- tools <- \
             {{cli, view, py}}"
        )),
        Role::DevOnly => Some(format!(
            "{to} is a dev-only crate (tests, automation); layered crates never name it"
        )),
        Role::Testkit => None,
    }
}

/// Checks every manifest against [`RULES`]; every violation, in manifest order.
pub fn check(manifests: &[Manifest]) -> Vec<Violation> {
    let by_name: BTreeMap<&str, &Manifest> =
        manifests.iter().map(|m| (m.name.as_str(), m)).collect();
    let mut out = Vec::new();
    for m in manifests {
        let Some(r) = rule(&m.name) else {
            out.push(Violation {
                krate: m.name.clone(),
                dep: None,
                rule: format!(
                    "workspace crate without a row in the layering table: add it to RULES in \
                     xtask/src/tidy.rs with its place in {}",
                    "format <- core <- {cpu, wgpu} <- facade <- tools <- {cli, view, py}"
                ),
            });
            continue;
        };
        if r.role == Role::Base {
            for d in &m.deps {
                if r.forbidden.contains(&d.name.as_str()) || by_name.contains_key(d.name.as_str()) {
                    out.push(Violation {
                        krate: m.name.clone(),
                        dep: Some((d.name.clone(), d.kind)),
                        rule: format!(
                            "{} sits below every layer and names no workspace crate, wgpu or \
                             anyhow (every crate may name it, so anything it named would be \
                             reachable from everywhere)",
                            m.name
                        ),
                    });
                }
            }
            continue;
        }
        let Role::Layer(height) = r.role else {
            // Dev-only crates and the testkit may name anything.
            continue;
        };
        for d in &m.deps {
            let v = |rule: String| Violation {
                krate: m.name.clone(),
                dep: Some((d.name.clone(), d.kind)),
                rule,
            };
            if r.forbidden.contains(&d.name.as_str())
                && !r.allowed.iter().any(|(a, _)| *a == d.name)
            {
                out.push(v(format!("{} must not name {}: {}", m.name, d.name, r.why)));
                continue;
            }
            if !by_name.contains_key(d.name.as_str()) {
                continue; // External crate, not forbidden.
            }
            if let Some(msg) = layer_edge(&m.name, height, &d.name) {
                out.push(v(msg));
                continue;
            }
            if rule(&d.name).is_some_and(|t| t.role == Role::Testkit) {
                if d.kind != DepKind::Dev {
                    out.push(v(format!(
                        "{} is test-only code: a library may name it as a dev-dependency only",
                        d.name
                    )));
                    continue;
                }
                if let Some(msg) = testkit_pull(&by_name, &m.name, height, &d.name) {
                    out.push(v(msg));
                }
            }
        }
    }
    out
}

/// What `testkit` pulls into the tests of `from` (its normal and build dependencies, through
/// workspace crates): the first crate that `from` could not name itself, with the path to it.
fn testkit_pull(
    by_name: &BTreeMap<&str, &Manifest>,
    from: &str,
    height: u8,
    testkit: &str,
) -> Option<String> {
    let mut parent: BTreeMap<&str, &str> = BTreeMap::new();
    let mut seen: BTreeSet<&str> = BTreeSet::from([testkit]);
    let mut queue = VecDeque::from([testkit]);
    while let Some(cur) = queue.pop_front() {
        let Some(m) = by_name.get(cur) else { continue };
        for d in m.deps.iter().filter(|d| d.kind != DepKind::Dev) {
            let Some((&next, _)) = by_name.get_key_value(d.name.as_str()) else {
                continue;
            };
            if !seen.insert(next) {
                continue;
            }
            parent.insert(next, cur);
            if next != from {
                if let Some(msg) = layer_edge(from, height, next) {
                    let mut path = vec![next];
                    while let Some(&p) = parent.get(path[path.len() - 1]) {
                        path.push(p);
                    }
                    path.reverse();
                    return Some(format!(
                        "{testkit} pulls in {next} (via {}), so {from}'s tests would depend \
                         on it: {msg}",
                        path.join(" -> ")
                    ));
                }
            }
            queue.push_back(next);
        }
    }
    None
}

/// The check's verdict once [`KNOWN_VIOLATIONS`] is taken into account.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Violations not in the allowlist: the check fails.
    pub unexpected: Vec<Violation>,
    /// Violations in the allowlist.
    pub known: Vec<Violation>,
    /// Allowlist entries that no longer occur: the check fails until they are deleted.
    pub stale: Vec<(String, String, DepKind)>,
}

impl Outcome {
    pub fn ok(&self) -> bool {
        self.unexpected.is_empty() && self.stale.is_empty()
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for v in &self.unexpected {
            writeln!(f, "layering violation: {v}")?;
        }
        for (k, d, kind) in &self.stale {
            writeln!(
                f,
                "stale allowlist entry: {k} no longer names {d} ({kind}); delete it from \
                 KNOWN_VIOLATIONS in xtask/src/tidy.rs"
            )?;
        }
        for v in &self.known {
            writeln!(f, "known violation (allowlisted): {v}")?;
        }
        Ok(())
    }
}

/// Splits `violations` by an allowlist, which must match exactly.
pub fn judge(violations: Vec<Violation>, allowlist: &[(&str, &str, DepKind)]) -> Outcome {
    let mut out = Outcome::default();
    for v in violations {
        if v.key().is_some_and(|k| allowlist.contains(&k)) {
            out.known.push(v);
        } else {
            out.unexpected.push(v);
        }
    }
    for &(k, d, kind) in allowlist {
        if !out.known.iter().any(|v| v.key() == Some((k, d, kind))) {
            out.stale.push((k.to_string(), d.to_string(), kind));
        }
    }
    out
}

/// Manifests out of `cargo metadata --format-version 1 --no-deps` JSON (workspace members).
pub fn from_metadata(json: &serde_json::Value) -> Result<Vec<Manifest>> {
    let members: BTreeSet<&str> = json["workspace_members"]
        .as_array()
        .context("cargo metadata: no workspace_members")?
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    let mut out = Vec::new();
    for p in json["packages"]
        .as_array()
        .context("cargo metadata: no packages")?
    {
        if !p["id"].as_str().is_some_and(|id| members.contains(id)) {
            continue;
        }
        let name = p["name"]
            .as_str()
            .context("cargo metadata: package without a name")?;
        let mut deps = Vec::new();
        for d in p["dependencies"].as_array().into_iter().flatten() {
            let dep = d["name"]
                .as_str()
                .with_context(|| format!("cargo metadata: a dependency of {name} has no name"))?;
            let kind = match d["kind"].as_str() {
                None => DepKind::Normal,
                Some("dev") => DepKind::Dev,
                Some("build") => DepKind::Build,
                Some(k) => bail!("cargo metadata: {name} names {dep} with unknown kind {k:?}"),
            };
            deps.push(Dep {
                name: dep.to_string(),
                kind,
            });
        }
        out.push(Manifest {
            name: name.to_string(),
            deps,
        });
    }
    Ok(out)
}

/// Every workspace crate's manifest, through `cargo metadata --no-deps` (no network, no build).
pub fn workspace_manifests(root: &Path) -> Result<Vec<Manifest>> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .arg("--manifest-path")
        .arg(root.join("Cargo.toml"))
        .output()
        .context("running cargo metadata")?;
    if !out.status.success() {
        bail!(
            "cargo metadata failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("parsing cargo metadata output")?;
    from_metadata(&json)
}

/// The workspace's layering verdict.
pub fn workspace_outcome(root: &Path) -> Result<Outcome> {
    Ok(judge(check(&workspace_manifests(root)?), KNOWN_VIOLATIONS))
}

pub fn run(_: &Args) -> Result<ExitCode> {
    println!("layering table (xtask/src/tidy.rs RULES):");
    for r in RULES {
        let mut line = format!("  {:<20} {:<9}", r.krate, height_name(r.role));
        let forbidden: Vec<&str> = (r.forbidden.iter().copied())
            .filter(|f| !r.allowed.iter().any(|(a, _)| a == f))
            .collect();
        if !forbidden.is_empty() {
            line.push_str(&format!(" never names {}", forbidden.join(", ")));
        }
        for (a, why) in r.allowed {
            line.push_str(&format!("; may name {a}: {why}"));
        }
        println!("{}", line.trim_end());
    }
    let outcome = workspace_outcome(&crate::root())?;
    print!("{outcome}");
    let sources = crate::tidy_sources::check_tree(&crate::root())?;
    for v in &sources {
        println!("  {v}");
    }
    if !sources.is_empty() {
        println!(
            "tidy: FAILED: {} source rule(s) broken in front ends",
            sources.len()
        );
        return Ok(ExitCode::from(1));
    }
    if outcome.ok() {
        println!(
            "tidy: layering ok ({} allowlisted violation(s))",
            outcome.known.len()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!(
            "tidy: FAILED: {} violation(s), {} stale allowlist entry(ies)",
            outcome.unexpected.len(),
            outcome.stale.len()
        );
        Ok(ExitCode::from(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A manifest from `name` and `(dep, kind)` pairs.
    fn m(name: &str, deps: &[(&str, DepKind)]) -> Manifest {
        Manifest {
            name: name.to_string(),
            deps: deps
                .iter()
                .map(|(d, k)| Dep {
                    name: d.to_string(),
                    kind: *k,
                })
                .collect(),
        }
    }

    use DepKind::{Build, Dev, Normal};

    /// The layering as ARCHITECTURE.md wants it, every crate in use.
    fn clean() -> Vec<Manifest> {
        vec![
            m(
                "nerf-asset-publish",
                &[("tempfile", Normal), ("thiserror", Normal)],
            ),
            m(
                "nerf-asset-format",
                &[
                    ("gltf", Normal),
                    ("proptest", Dev),
                    ("nerf-asset-publish", Normal),
                ],
            ),
            m("nerf-asset-core", &[("nerf-asset-format", Normal)]),
            m(
                "nerf-asset-cpu",
                &[
                    ("nerf-asset-core", Normal),
                    ("nerf-asset-format", Normal),
                    ("nerf-asset-testkit", Dev),
                ],
            ),
            m(
                "nerf-asset-wgpu",
                &[
                    ("nerf-asset-core", Normal),
                    ("wgpu", Normal),
                    ("nerf-asset-testkit", Dev),
                ],
            ),
            m(
                "nerf-asset",
                &[
                    ("nerf-asset-cpu", Normal),
                    ("nerf-asset-wgpu", Normal),
                    ("nerf-asset-core", Normal),
                ],
            ),
            m(
                "nerf-asset-tools",
                &[
                    ("nerf-asset", Normal),
                    ("nerf-asset-cpu", Dev),
                    ("nerf-asset-testkit", Dev),
                ],
            ),
            m(
                "nerf-asset-cli",
                &[
                    ("nerf-asset", Normal),
                    ("nerf-asset-tools", Normal),
                    ("nerf-asset-core", Normal),
                    ("anyhow", Normal),
                ],
            ),
            m(
                "nerf-asset-view",
                &[("nerf-asset", Normal), ("wgpu", Normal)],
            ),
            m("nerf-asset-py", &[("nerf-asset", Normal)]),
            m(
                "nerf-asset-testkit",
                &[("nerf-asset-core", Normal), ("nerf-asset-format", Normal)],
            ),
            m(
                "nerf-asset-tests",
                &[
                    ("nerf-asset-cpu", Normal),
                    ("nerf-asset-wgpu", Normal),
                    ("wgpu", Normal),
                    ("nerf-asset-testkit", Normal),
                ],
            ),
            m(
                "xtask",
                &[
                    ("nerf-asset-cpu", Normal),
                    ("nerf-asset-tools", Normal),
                    ("anyhow", Normal),
                ],
            ),
        ]
    }

    /// `clean()` with `edit` applied to the manifest of `krate`.
    fn with(krate: &str, edit: impl FnOnce(&mut Manifest)) -> Vec<Manifest> {
        let mut ms = clean();
        edit(
            ms.iter_mut()
                .find(|x| x.name == krate)
                .expect("crate in clean()"),
        );
        ms
    }

    fn add(krate: &str, dep: &str, kind: DepKind) -> Vec<Manifest> {
        with(krate, |x| {
            x.deps.push(Dep {
                name: dep.to_string(),
                kind,
            })
        })
    }

    /// The one violation `ms` must have, naming `krate -> dep (kind)`; returns its rule text.
    fn only(ms: &[Manifest], krate: &str, dep: &str, kind: DepKind) -> String {
        let v = check(ms);
        assert_eq!(v.len(), 1, "expected one violation, got {v:#?}");
        assert_eq!(v[0].krate, krate);
        assert_eq!(v[0].dep, Some((dep.to_string(), kind)), "{v:#?}");
        v[0].rule.clone()
    }

    // Rule: the base crate names no workspace crate, and every crate may name it.
    #[test]
    fn the_base_crate_is_below_everything() {
        for dep in ["nerf-asset-format", "nerf-asset-testkit", "anyhow", "wgpu"] {
            for kind in [Normal, Dev] {
                let rule = only(
                    &add("nerf-asset-publish", dep, kind),
                    "nerf-asset-publish",
                    dep,
                    kind,
                );
                assert!(rule.contains("below every layer"), "{rule}");
            }
        }
        for krate in [
            "nerf-asset-core",
            "nerf-asset-cli",
            "nerf-asset-testkit",
            "xtask",
        ] {
            assert_eq!(check(&add(krate, "nerf-asset-publish", Normal)), vec![]);
        }
    }

    #[test]
    fn clean_layering_passes() {
        assert_eq!(check(&clean()), vec![]);
    }

    #[test]
    fn every_rule_row_is_unique() {
        let names: BTreeSet<&str> = RULES.iter().map(|r| r.krate).collect();
        assert_eq!(names.len(), RULES.len());
    }

    // Rule: a crate depends only on crates below it.
    #[test]
    fn upward_dependency_is_reported() {
        let rule = only(
            &add("nerf-asset-format", "nerf-asset-core", Normal),
            "nerf-asset-format",
            "nerf-asset-core",
            Normal,
        );
        assert!(rule.contains("sits above nerf-asset-format"), "{rule}");
        only(
            &add("nerf-asset-cpu", "nerf-asset", Normal),
            "nerf-asset-cpu",
            "nerf-asset",
            Normal,
        );
        only(
            &add("nerf-asset-tools", "nerf-asset-cli", Normal),
            "nerf-asset-tools",
            "nerf-asset-cli",
            Normal,
        );
    }

    // Rule: dev- and build-dependencies are held to the same layering.
    #[test]
    fn dev_and_build_dependencies_count() {
        only(
            &add("nerf-asset-core", "nerf-asset-cpu", Dev),
            "nerf-asset-core",
            "nerf-asset-cpu",
            Dev,
        );
        only(
            &add("nerf-asset", "nerf-asset-cli", Build),
            "nerf-asset",
            "nerf-asset-cli",
            Build,
        );
    }

    // Rule: cpu and wgpu never depend on each other, dev-dependencies included.
    #[test]
    fn backends_never_name_each_other() {
        let rule = only(
            &add("nerf-asset-cpu", "nerf-asset-wgpu", Dev),
            "nerf-asset-cpu",
            "nerf-asset-wgpu",
            Dev,
        );
        assert!(rule.contains("both at height 2"), "{rule}");
        only(
            &add("nerf-asset-wgpu", "nerf-asset-cpu", Normal),
            "nerf-asset-wgpu",
            "nerf-asset-cpu",
            Normal,
        );
    }

    // Rule: format, core and cpu never name wgpu.
    #[test]
    fn below_the_gpu_backend_nobody_names_wgpu() {
        for krate in ["nerf-asset-format", "nerf-asset-core", "nerf-asset-cpu"] {
            only(&add(krate, "wgpu", Normal), krate, "wgpu", Normal);
        }
    }

    // Rule: anyhow only in the CLI and xtask.
    #[test]
    fn libraries_never_name_anyhow() {
        for krate in [
            "nerf-asset-format",
            "nerf-asset-core",
            "nerf-asset-cpu",
            "nerf-asset-wgpu",
            "nerf-asset",
            "nerf-asset-tools",
        ] {
            only(&add(krate, "anyhow", Normal), krate, "anyhow", Normal);
        }
    }

    // Rule: front ends name neither a backend crate nor wgpu.
    #[test]
    fn front_ends_never_name_backends_or_wgpu() {
        for krate in ["nerf-asset-cli", "nerf-asset-py"] {
            for dep in ["nerf-asset-cpu", "nerf-asset-wgpu", "wgpu"] {
                for kind in [Normal, Dev] {
                    let rule = only(&add(krate, dep, kind), krate, dep, kind);
                    assert!(rule.contains("never name a backend crate"), "{rule}");
                }
            }
        }
    }

    // Rule: the viewer's window surface may name wgpu, and nothing else of the backends.
    #[test]
    fn viewer_may_name_wgpu_only() {
        assert_eq!(check(&add("nerf-asset-view", "wgpu", Dev)), vec![]);
        for dep in ["nerf-asset-cpu", "nerf-asset-wgpu"] {
            only(
                &add("nerf-asset-view", dep, Normal),
                "nerf-asset-view",
                dep,
                Normal,
            );
        }
    }

    // Rule: dev-only crates may name anything, and no layered crate names them.
    #[test]
    fn dev_only_crates_name_anything_and_are_named_by_none() {
        let everything: Vec<(&str, DepKind)> = RULES
            .iter()
            .map(|r| (r.krate, Normal))
            .chain([("wgpu", Normal), ("anyhow", Build)])
            .collect();
        let mut ms = clean();
        ms.push(m("nerf-asset-fuzz", &everything));
        assert_eq!(check(&ms), vec![]);
        only(
            &add("nerf-asset-cpu", "nerf-asset-tests", Dev),
            "nerf-asset-cpu",
            "nerf-asset-tests",
            Dev,
        );
        only(
            &add("nerf-asset-cli", "xtask", Build),
            "nerf-asset-cli",
            "xtask",
            Build,
        );
    }

    // Rule: a library names the testkit as a dev-dependency only.
    #[test]
    fn testkit_is_a_dev_dependency_only() {
        let rule = only(
            &add("nerf-asset-core", "nerf-asset-testkit", Normal),
            "nerf-asset-core",
            "nerf-asset-testkit",
            Normal,
        );
        assert!(rule.contains("dev-dependency only"), "{rule}");
    }

    // Rule: what the testkit pulls in (through workspace crates) must sit below its user.
    #[test]
    fn testkit_pulling_in_a_higher_crate_is_reported() {
        // Directly: cpu's tests would link the GPU backend.
        let rule = only(
            &add("nerf-asset-testkit", "nerf-asset-wgpu", Normal),
            "nerf-asset-cpu",
            "nerf-asset-testkit",
            Dev,
        );
        assert!(
            rule.contains("via nerf-asset-testkit -> nerf-asset-wgpu"),
            "{rule}"
        );
        assert!(rule.contains("both at height 2"), "{rule}");
        // Transitively, through the facade: both backends' tests would link the facade.
        let ms = add("nerf-asset-testkit", "nerf-asset", Build);
        let v = check(&ms);
        let users: Vec<&str> = v.iter().map(|v| v.krate.as_str()).collect();
        assert_eq!(users, ["nerf-asset-cpu", "nerf-asset-wgpu"], "{v:#?}");
        assert!(
            v[0].rule.contains("via nerf-asset-testkit -> nerf-asset"),
            "{v:#?}"
        );
        // Tools sits above the facade: the same testkit is fine for it.
        assert!(v.iter().all(|v| v.krate != "nerf-asset-tools"));
    }

    // Rule: the testkit's own dev-dependencies are not pulled into its users.
    #[test]
    fn testkit_dev_dependencies_do_not_propagate() {
        assert_eq!(
            check(&add("nerf-asset-testkit", "nerf-asset-wgpu", Dev)),
            vec![]
        );
    }

    // Rule: a testkit depending on the crate under test is fine (the usual dev cycle).
    #[test]
    fn testkit_may_depend_on_its_user() {
        assert_eq!(
            check(&add("nerf-asset-testkit", "nerf-asset-cpu", Normal))
                .iter()
                .map(|v| v.krate.as_str())
                .collect::<Vec<_>>(),
            // wgpu's tests would then link cpu: that one is still a violation.
            ["nerf-asset-wgpu"]
        );
    }

    // Rule: every workspace crate has a row.
    #[test]
    fn unknown_crate_is_reported() {
        let mut ms = clean();
        ms.push(m("nerf-asset-extra", &[("nerf-asset", Normal)]));
        let v = check(&ms);
        assert_eq!(v.len(), 1, "{v:#?}");
        assert_eq!(
            (v[0].krate.as_str(), &v[0].dep),
            ("nerf-asset-extra", &None)
        );
        assert!(v[0].rule.contains("add it to RULES"), "{}", v[0].rule);
    }

    #[test]
    fn allowlist_must_be_exact() {
        let ms = add("nerf-asset-cli", "wgpu", Normal);
        // Allowlisted: passes, and the violation is still listed.
        let o = judge(check(&ms), &[("nerf-asset-cli", "wgpu", Normal)]);
        assert!(o.ok(), "{o}");
        assert_eq!(o.known.len(), 1);
        // Fixed but still allowlisted: fails with a stale entry.
        let o = judge(check(&clean()), &[("nerf-asset-cli", "wgpu", Normal)]);
        assert!(!o.ok());
        assert!(o.to_string().contains("stale allowlist entry"), "{o}");
        // The kind is part of the entry.
        let o = judge(check(&ms), &[("nerf-asset-cli", "wgpu", Dev)]);
        assert_eq!((o.unexpected.len(), o.stale.len()), (1, 1), "{o}");
    }

    #[test]
    fn metadata_names_packages_not_renames() {
        let json = serde_json::json!({
            "workspace_members": ["a-id"],
            "packages": [
                { "id": "a-id", "name": "nerf-asset-cli", "dependencies": [
                    { "name": "wgpu", "rename": "gpu", "kind": null },
                    { "name": "nerf-asset-cpu", "kind": "dev" },
                    { "name": "cc", "kind": "build" },
                ] },
                { "id": "not-a-member", "name": "other", "dependencies": [] },
            ],
        });
        let ms = from_metadata(&json).unwrap();
        assert_eq!(
            ms,
            [m(
                "nerf-asset-cli",
                &[("wgpu", Normal), ("nerf-asset-cpu", Dev), ("cc", Build)]
            )]
        );
    }

    /// The real workspace against the table, with [`KNOWN_VIOLATIONS`] (which must be exact).
    #[test]
    fn workspace_layering() {
        let outcome = workspace_outcome(&crate::root()).expect("reading the workspace manifests");
        assert!(
            outcome.ok(),
            "the crate layering of ARCHITECTURE.md is broken (`cargo xtask tidy`):\n{outcome}"
        );
    }
}
