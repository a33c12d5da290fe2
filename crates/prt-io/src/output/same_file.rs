//! Whether two paths name one file: the same inode when both exist (hard links and symlinks
//! included), else the same absolute path once the folder is resolved. Used to refuse an output
//! that would overwrite an input of the run, or two outputs of one run that are one file.

use std::path::{Path, PathBuf};

/// `path` absolute, with its folder resolved (symlinks followed) where the folder exists.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => dir
            .canonicalize()
            .map(|d| d.join(name))
            .unwrap_or_else(|_| abs.clone()),
        _ => abs,
    }
}

/// True when `a` and `b` are one file (module docs).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    resolved(a) == resolved(b)
}

/// A file a run reads or writes, with the words that name it in a message (`-o`, `--report`,
/// `the input asset`, `a layer the input composes`, `the probe`).
#[derive(Debug, Clone)]
pub struct Role<'a> {
    pub what: &'a str,
    pub path: &'a Path,
}

/// Refuses a run whose outputs overwrite one of its inputs or one another: the message names
/// both roles and the file.
pub fn check_distinct(outputs: &[Role<'_>], inputs: &[Role<'_>]) -> Result<(), String> {
    for (i, o) in outputs.iter().enumerate() {
        if let Some(q) = outputs[..i].iter().find(|q| same_file(q.path, o.path)) {
            return Err(format!(
                "{} {} and {} {} are one file: one would overwrite the other",
                q.what,
                q.path.display(),
                o.what,
                o.path.display()
            ));
        }
        if let Some(inp) = inputs.iter().find(|r| same_file(r.path, o.path)) {
            return Err(format!(
                "{} {} is {} ({}): the bake would overwrite what it reads",
                o.what,
                o.path.display(),
                inp.what,
                inp.path.display()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_and_spellings_of_one_file_are_one_file() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.usda");
        std::fs::write(&a, "x").unwrap();
        let sub = d.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        // Another spelling, a hard link and (unix) a symlink name the same file.
        assert!(same_file(&a, &sub.join("../a.usda")));
        let hard = d.path().join("hard.usda");
        std::fs::hard_link(&a, &hard).unwrap();
        assert!(same_file(&a, &hard));
        #[cfg(unix)]
        {
            let soft = d.path().join("soft.usda");
            std::os::unix::fs::symlink(&a, &soft).unwrap();
            assert!(same_file(&soft, &a));
        }
        // A file that does not exist yet: compared by its resolved path.
        let new = d.path().join("new.json");
        assert!(same_file(&new, &sub.join("../new.json")));
        assert!(!same_file(&new, &a));
        assert!(!same_file(&a, &d.path().join("b.usda")));
    }

    #[test]
    fn outputs_over_inputs_or_each_other_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let scene = d.path().join("scene.usda");
        std::fs::write(&scene, "x").unwrap();
        let out = d.path().join("out.usda");
        let inputs = [Role {
            what: "the input asset",
            path: &scene,
        }];
        let o = |what, path| Role { what, path };
        assert!(check_distinct(&[o("-o", &out)], &inputs).is_ok());
        let e = check_distinct(&[o("-o", &scene)], &inputs).unwrap_err();
        assert!(e.contains("is the input asset"), "{e}");
        let e = check_distinct(&[o("-o", &out), o("--report", &out)], &inputs).unwrap_err();
        assert!(e.contains("are one file"), "{e}");
    }
}
