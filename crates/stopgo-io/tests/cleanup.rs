//! The cleanup registry: registered temporary paths are removed, others kept
//! (its own test binary, so no other test's temporary files are registered).

use stopgo_io::cleanup::{register, remove_all, unregister};

#[test]
fn registered_paths_are_removed_and_unregistered_ones_kept() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("a"), d.path().join("b"), d.path().join("c"));
    std::fs::write(&a, "x").unwrap();
    std::fs::write(&b, "x").unwrap();
    std::fs::create_dir(&c).unwrap();
    std::fs::write(c.join("f"), "x").unwrap();
    register(&a);
    register(&b);
    register(&c);
    unregister(&b);
    assert_eq!(remove_all(), 2);
    assert!(!a.exists() && b.exists() && !c.exists());
}
