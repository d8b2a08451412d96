//! A sweep and its file, SWEEP.toml: a base parameter file, overrides for every row, and
//! one `[[row]]` per run with its name, description and overrides (each exactly a
//! `--set section.key=value` string); a row may name its own `base`. Paths are relative to
//! the sweep file. Loading checks everything a run would refuse later: unknown keys,
//! duplicate or unsafe row names, and every row's parameters resolving.

use crate::config::Params;
use crate::{Error, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The parameter file every row starts from (absolute once loaded).
    pub base: PathBuf,
    pub description: String,
    /// Overrides applied to every row, before the row's own.
    pub defaults: Vec<String>,
    pub rows: Vec<Row>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    /// The row's directory name in the sweep's directory (the thesis's run ID where it
    /// has one).
    pub name: String,
    pub description: String,
    /// `section.key=value` overrides, after the sweep's defaults.
    pub set: Vec<String>,
    /// Its own parameter file in place of the sweep's base.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<PathBuf>,
}

const TOP_KEYS: [&str; 4] = ["base", "description", "set", "row"];
const ROW_KEYS: [&str; 4] = ["name", "description", "set", "base"];

/// Names a row may not take: the sweep directory's own files and folders.
const RESERVED: [&str; 4] = ["sweep.toml", "summary.csv", "sweep.sbatch", "slurm"];

impl Sweep {
    /// The sweep file `path`, its paths made absolute, validated.
    pub fn load(path: &Path) -> Result<Sweep> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let source = path.display().to_string();
        let err = |message: String| Error::Params {
            path: source.clone(),
            message,
        };
        let table: toml::Table = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        let here = path.parent().unwrap_or(Path::new("."));
        let here = std::fs::canonicalize(if here.as_os_str().is_empty() {
            Path::new(".")
        } else {
            here
        })
        .map_err(|e| Error::io(here, e))?;
        let sweep = from_table(&table, &here).map_err(err)?;
        sweep.validate(&source)?;
        Ok(sweep)
    }

    /// The overrides of row `i`: its name as `run.name`, the defaults, its own.
    pub fn overrides(&self, i: usize) -> Vec<String> {
        let row = &self.rows[i];
        let mut all = vec![format!("run.name={:?}", row.name)];
        all.extend(self.defaults.iter().cloned());
        all.extend(row.set.iter().cloned());
        all
    }

    /// The parameter file row `i` starts from.
    pub fn base_of(&self, i: usize) -> &Path {
        self.rows[i].base.as_deref().unwrap_or(&self.base)
    }

    /// The resolved parameters of row `i`.
    pub fn params(&self, i: usize) -> Result<Params> {
        Params::from_file(self.base_of(i), &self.overrides(i))
    }

    /// Every row named safely and once, and its parameters resolving; an error names
    /// `source` (the sweep file), the row and the override that fails.
    pub fn validate(&self, source: &str) -> Result<()> {
        let err = |message: String| Error::Params {
            path: source.to_string(),
            message,
        };
        if self.rows.is_empty() {
            return Err(err("no [[row]]: a sweep needs at least one row".into()));
        }
        for (i, row) in self.rows.iter().enumerate() {
            check_name(&row.name).map_err(|m| err(format!("row {i}: {m}")))?;
            if let Some(j) = self.rows[..i].iter().position(|r| r.name == row.name) {
                return Err(err(format!(
                    "row {i}: the name `{}` is row {j}'s too; each row needs its own (it is its directory)",
                    row.name
                )));
            }
            self.params(i).map_err(|e| {
                err(format!(
                    "row {i} (`{}`): {}",
                    row.name,
                    self.failing_override(i, e)
                ))
            })?;
        }
        Ok(())
    }

    /// Why row `i` does not resolve: the first override that makes it fail, with the
    /// error, or the base file's own error.
    fn failing_override(&self, i: usize, whole: Error) -> String {
        let all = self.overrides(i);
        let base = self.base_of(i);
        if let Err(e) = Params::from_file(base, &[]) {
            return e.to_string();
        }
        for k in 1..=all.len() {
            if let Err(e) = Params::from_file(base, &all[..k]) {
                return format!("the override `{}` fails: {e}", all[k - 1]);
            }
        }
        whole.to_string()
    }

    /// The sweep as a sweep file, with absolute paths.
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct File<'a> {
            base: &'a Path,
            description: &'a str,
            set: &'a [String],
            row: &'a [Row],
        }
        toml::to_string(&File {
            base: &self.base,
            description: &self.description,
            set: &self.defaults,
            row: &self.rows,
        })
        .expect("a sweep serialises")
    }
}

/// A safe directory name: letters, digits, `-`, `_` and `.`, not first a `.` or `-`, not
/// one of the sweep directory's own names.
fn check_name(name: &str) -> std::result::Result<(), String> {
    let chars_ok = name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    let ok = !name.is_empty()
        && name.len() <= 100
        && chars_ok
        && !name.starts_with(['.', '-'])
        && !RESERVED.contains(&name);
    if ok {
        Ok(())
    } else {
        Err(format!(
            "name {name:?}: must be a directory name of letters, digits, '-', '_' and '.' \
             (not first '.' or '-', at most 100 characters, not one of {})",
            RESERVED.join(", ")
        ))
    }
}

/// The sweep of a parsed sweep file whose folder is `here`.
fn from_table(table: &toml::Table, here: &Path) -> std::result::Result<Sweep, String> {
    unknown_keys(table, &TOP_KEYS, "the sweep")?;
    let base = path_of(table, "base", here, "the sweep")?
        .ok_or("no `base`: name the parameter file the rows start from")?;
    let rows = match table.get("row") {
        None => Vec::new(),
        Some(toml::Value::Array(rows)) => rows
            .iter()
            .enumerate()
            .map(|(i, r)| row_of(i, r, here))
            .collect::<std::result::Result<_, _>>()?,
        Some(_) => return Err("`row` must be [[row]] tables".into()),
    };
    Ok(Sweep {
        base,
        description: text_of(table, "description", "the sweep")?,
        defaults: list_of(table, "set", "the sweep")?,
        rows,
    })
}

fn row_of(i: usize, value: &toml::Value, here: &Path) -> std::result::Result<Row, String> {
    let what = format!("row {i}");
    let t = value
        .as_table()
        .ok_or_else(|| format!("{what}: must be a [[row]] table"))?;
    let name = t
        .get("name")
        .and_then(|v| v.as_str())
        .ok_or_else(|| format!("{what}: no `name` (a string: its directory)"))?;
    let what = format!("row {i} (`{name}`)");
    unknown_keys(t, &ROW_KEYS, &what)?;
    Ok(Row {
        name: name.to_string(),
        description: text_of(t, "description", &what)?,
        set: list_of(t, "set", &what)?,
        base: path_of(t, "base", here, &what)?,
    })
}

fn unknown_keys(t: &toml::Table, allowed: &[&str], what: &str) -> std::result::Result<(), String> {
    match t.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(format!(
            "{what}: unknown key `{k}`; allowed: {}",
            allowed.join(", ")
        )),
        None => Ok(()),
    }
}

fn text_of(t: &toml::Table, key: &str, what: &str) -> std::result::Result<String, String> {
    match t.get(key) {
        None => Ok(String::new()),
        Some(toml::Value::String(s)) => Ok(s.clone()),
        Some(_) => Err(format!("{what}: `{key}` must be a string")),
    }
}

fn list_of(t: &toml::Table, key: &str, what: &str) -> std::result::Result<Vec<String>, String> {
    let bad = || format!("{what}: `{key}` must be a list of \"section.key=value\" strings");
    match t.get(key) {
        None => Ok(Vec::new()),
        Some(toml::Value::Array(items)) => items
            .iter()
            .map(|v| v.as_str().map(str::to_string).ok_or_else(bad))
            .collect(),
        Some(_) => Err(bad()),
    }
}

/// A path key, relative to `here`, made absolute; the file must exist.
fn path_of(
    t: &toml::Table,
    key: &str,
    here: &Path,
    what: &str,
) -> std::result::Result<Option<PathBuf>, String> {
    let Some(v) = t.get(key) else { return Ok(None) };
    let rel = v
        .as_str()
        .ok_or_else(|| format!("{what}: `{key}` must be a path (a string)"))?;
    let path = here.join(rel);
    std::fs::canonicalize(&path)
        .map(Some)
        .map_err(|e| format!("{what}: {key} = {rel:?}: {}: {e}", path.display()))
}
