//! The publish guarantees: what survives `Never`, what `Force` replaces, the mode, no
//! temporary file left behind, symlinks at the target.

use super::*;

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_new_file_is_published_and_no_temp_is_left() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    publish_bytes(&a, b"new", Overwrite::Never).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"new");
    assert_eq!(names(dir.path()), ["a.png"]);
}

#[test]
fn never_keeps_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("keep.gltf");
    std::fs::write(&a, b"old").unwrap();
    let e = publish_bytes(&a, b"new", Overwrite::Never).unwrap_err();
    assert!(e.is_exists(), "{e}");
    assert_eq!(e.path(), a);
    assert!(e.to_string().contains("keep.gltf"), "{e}");
    assert_eq!(std::fs::read(&a).unwrap(), b"old");
    assert_eq!(names(dir.path()), ["keep.gltf"]);
}

#[test]
fn never_keeps_a_file_that_appears_while_writing() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("race.glb");
    let e = publish(&a, Overwrite::Never, |w| {
        w.write_all(b"ours")?;
        // Another process creates the output meanwhile.
        std::fs::write(&a, b"theirs")
    })
    .unwrap_err();
    assert!(e.is_exists(), "{e}");
    assert_eq!(std::fs::read(&a).unwrap(), b"theirs");
    assert_eq!(names(dir.path()), ["race.glb"]);
}

#[test]
fn force_replaces_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("out.png");
    std::fs::write(&a, b"old").unwrap();
    publish_bytes(&a, b"new", Overwrite::Force).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"new");
    assert_eq!(names(dir.path()), ["out.png"]);
}

#[test]
fn a_failed_write_changes_nothing_and_leaves_no_temp() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("keep.png");
    std::fs::write(&a, b"old").unwrap();
    let e = publish(&a, Overwrite::Force, |w| {
        w.write_all(b"half")?;
        Err(io::Error::other("late failure"))
    })
    .unwrap_err();
    assert!(!e.is_exists());
    assert!(e.to_string().contains("late failure"), "{e}");
    assert!(e.to_string().contains("keep.png"), "{e}");
    assert_eq!(std::fs::read(&a).unwrap(), b"old");
    assert_eq!(names(dir.path()), ["keep.png"]);
}

#[test]
fn the_temporary_file_sits_beside_the_target_with_its_extension() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("frame.mp4");
    let p = Pending::new(&a).unwrap();
    assert_eq!(p.path().parent(), Some(dir.path()));
    let name = p.path().file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with(".frame.mp4.") && name.ends_with(".tmp.mp4"),
        "{name}"
    );
    // Another program writes the file by name (replacing it), then it is published.
    std::fs::remove_file(p.path()).unwrap();
    std::fs::write(p.path(), b"video").unwrap();
    p.commit(Overwrite::Never).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"video");
    assert_eq!(names(dir.path()), ["frame.mp4"]);
    // Two pending files for one target do not collide; dropped, they are removed.
    let (x, y) = (Pending::new(&a).unwrap(), Pending::new(&a).unwrap());
    assert_ne!(x.path(), y.path());
    drop((x, y));
    assert_eq!(names(dir.path()), ["frame.mp4"]);
}

#[test]
fn not_a_file_name_is_refused() {
    let e = publish_bytes(Path::new(".."), b"x", Overwrite::Force).unwrap_err();
    assert!(matches!(e, PublishError::NotAFile { .. }), "{e}");
}

#[test]
fn a_missing_directory_is_an_error_naming_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("no/such/dir/a.png");
    let e = publish_bytes(&a, b"x", Overwrite::Force).unwrap_err();
    assert!(e.to_string().contains("no/such/dir/a.png"), "{e}");
}

#[cfg(unix)]
#[test]
fn the_mode_is_what_file_create_gives_under_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    // `File::create` asks for 0666 and the kernel applies the process umask: the reference,
    // whatever the umask of the machine running the test.
    let probe = dir.path().join("probe");
    std::fs::File::create(&probe).unwrap();
    let want = std::fs::metadata(&probe).unwrap().permissions().mode() & 0o777;
    let a = dir.path().join("a.png");
    publish_bytes(&a, b"x", Overwrite::Never).unwrap();
    let got = std::fs::metadata(&a).unwrap().permissions().mode() & 0o777;
    assert_eq!(got, want, "published {got:o}, File::create gives {want:o}");
    // Not tempfile's private 0600 (group/other bits survive a usual umask).
    assert_ne!(got, 0o600, "published file is owner-only");
}

#[cfg(unix)]
#[test]
fn a_symlink_at_the_target_is_replaced_under_force_and_kept_under_never() {
    let dir = tempfile::tempdir().unwrap();
    let elsewhere = dir.path().join("elsewhere.txt");
    std::fs::write(&elsewhere, b"precious").unwrap();
    let link = dir.path().join("out.png");
    std::os::unix::fs::symlink(&elsewhere, &link).unwrap();

    let e = publish_bytes(&link, b"new", Overwrite::Never).unwrap_err();
    assert!(e.is_exists(), "{e}");
    assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
    assert_eq!(std::fs::read(&elsewhere).unwrap(), b"precious");

    // A dangling symlink is still something at the target.
    let dangling = dir.path().join("dangling.png");
    std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
    let e = publish_bytes(&dangling, b"new", Overwrite::Never).unwrap_err();
    assert!(e.is_exists(), "{e}");
    assert!(!dir.path().join("nowhere").exists());

    publish_bytes(&link, b"new", Overwrite::Force).unwrap();
    assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());
    assert_eq!(std::fs::read(&link).unwrap(), b"new");
    assert_eq!(std::fs::read(&elsewhere).unwrap(), b"precious");
    assert_eq!(
        names(dir.path()),
        ["dangling.png", "elsewhere.txt", "out.png"]
    );
}

#[test]
fn from_force_maps_the_flag() {
    assert_eq!(Overwrite::from_force(true), Overwrite::Force);
    assert_eq!(Overwrite::from_force(false), Overwrite::Never);
}
