//! README's library section is `examples/readme.rs` verbatim, and that code runs.

use std::path::Path;

mod readme {
    include!("../examples/readme.rs");

    pub fn run() -> Result<(), nerf_asset::Error> {
        main()
    }
}

fn workspace_root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The first ```rust block after the `## Library` heading.
fn library_block(readme: &str) -> Option<String> {
    let section = &readme[readme.find("\n## Library")?..];
    let start = section.find("```rust\n")? + "```rust\n".len();
    let len = section[start..].find("```")?;
    Some(section[start..start + len].to_string())
}

#[test]
fn readme_library_section_is_the_example_and_runs() {
    let root = workspace_root();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let block = library_block(&readme).expect("README.md has a ```rust block under ## Library");
    let example = include_str!("../examples/readme.rs");
    assert_eq!(
        block, example,
        "README.md's library block differs from crates/nerf-asset/examples/readme.rs: copy one to the other"
    );
    // Run it where README's paths are relative to: a scratch copy of the workspace root's
    // fixture, so the PNG it writes lands in a temporary folder.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("fixtures/valid")).unwrap();
    std::fs::copy(
        root.join("fixtures/valid/two-spheres.gltf"),
        dir.path().join("fixtures/valid/two-spheres.gltf"),
    )
    .unwrap();
    std::env::set_current_dir(dir.path()).unwrap();
    readme::run().unwrap();
    let png = std::fs::read(dir.path().join("two-spheres-256.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}
