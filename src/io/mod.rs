//! Reading measurement files and rig files, validated once, with errors that
//! name the file, the line and the column and say what was expected.
//!
//! CSV files have a header row; columns may come in any order and extra
//! columns are ignored. Lines starting with `#` are comments (the bundled files
//! use them to say where their numbers come from); line numbers in messages
//! count every physical line of the file, comments included, so they match
//! what an editor shows.

pub mod measurements;

pub mod rigfile;
pub mod strategy_file;

use crate::ranges;
use std::path::Path;

/// Everything that can be wrong with an input file.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{file}, line {line}: `# provenance: {found}`: expected measured, reconstructed or synthetic")]
    Provenance {
        file: String,
        line: u64,
        found: String,
    },
    #[error("{file}: no such file, and no bundled track of that name (bundled: {bundled})")]
    NoTrack { file: String, bundled: String },
    #[error("{file}: not a regular file (a FIFO, a device or a directory is refused: it may block or never end)")]
    NotRegular { file: String },
    #[error("{file}: {bytes} bytes; an input may hold at most {cap} bytes")]
    TooLarge { file: String, bytes: u64, cap: u64 },
    #[error("{file}: not UTF-8 text (an invalid byte at offset {offset}, line {line}); save it as UTF-8 (or plain ASCII) text")]
    NotUtf8 {
        file: String,
        offset: usize,
        line: usize,
    },
    #[error("{file}: cannot read the file")]
    Unreadable {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}, line {line}: the file has no header row; expected the columns {expected}")]
    Empty {
        file: String,
        line: u64,
        expected: String,
    },
    #[error("{file}, line {line}: missing column `{column}`; the header has {found}, expected the columns {expected}")]
    MissingColumn {
        file: String,
        line: u64,
        column: String,
        found: String,
        /// The expected columns, and why this one may be missing (semicolons, another unit suffix).
        expected: String,
    },
    #[error("{file}, line {line}, column {col} (`{column}`): `{cell}` is not a finite number; expected {expected}")]
    NotNumber {
        file: String,
        line: u64,
        col: usize,
        column: String,
        cell: String,
        expected: String,
    },
    #[error("{file}, line {line}, column {col} (`{column}`): {cell} is not allowed; expected {expected}")]
    BadValue {
        file: String,
        line: u64,
        col: usize,
        column: String,
        cell: String,
        expected: String,
    },
    #[error("{file}, line {line}: the file is separated by semicolons (decimal commas?): vera-rig reads comma-separated CSV with decimal points; expected the columns {expected} (in a spreadsheet: save as CSV with the comma as separator and the point as decimal mark)")]
    Semicolons {
        file: String,
        line: u64,
        expected: String,
    },
    #[error("{file}, line {line}: the row has {got} cells but the header has {want}")]
    Ragged {
        file: String,
        line: u64,
        got: usize,
        want: usize,
    },
    #[error("{file}, line {line}: malformed CSV ({msg})")]
    Csv {
        file: String,
        line: u64,
        msg: String,
    },
    #[error("{file}: {what}")]
    TooFew { file: String, what: String },
    #[error("{file}, line {line}: {msg}")]
    Rule {
        file: String,
        line: usize,
        msg: String,
    },
    #[error("{file}, line {line}, column {column}: {msg}")]
    Json {
        file: String,
        line: usize,
        column: usize,
        msg: String,
    },
    #[error("{file}: `{key}` = {value} is not allowed; expected {expected}")]
    BadRigValue {
        file: String,
        key: String,
        value: f64,
        expected: String,
    },
}

/// A parsed CSV file: header, rows with their physical line numbers.
#[derive(Debug, Clone)]
pub struct Table {
    pub file: String,
    pub header: Vec<String>,
    pub header_line: u64,
    pub rows: Vec<Row>,
    /// What the file declares in a `# provenance: measured | reconstructed |
    /// synthetic` comment line, if it does.
    pub provenance: Option<String>,
}

/// `text` as CSV comment lines: each of its lines prefixed by `# `.
pub(crate) fn comment_lines(text: &str) -> String {
    text.lines().map(|line| format!("# {line}\n")).collect()
}

/// The provenances a data file may declare.
pub const PROVENANCES: [&str; 3] = ["measured", "reconstructed", "synthetic"];

/// The `# provenance: …` a comment line declares: `Some(Ok(value))`,
/// `Some(Err(found))` for a value not in [`PROVENANCES`], `None` for any other line.
fn declared_provenance(line: &str) -> Option<Result<String, String>> {
    let rest = line.trim().strip_prefix('#')?.trim();
    let value = rest.strip_prefix("provenance:")?.trim().to_lowercase();
    Some(if PROVENANCES.contains(&value.as_str()) {
        Ok(value)
    } else {
        Err(value)
    })
}

/// The provenance a data file declares (None: none declared, or unreadable).
pub(crate) fn provenance_of(path: &Path) -> Option<String> {
    let text = read_text(path).ok()?;
    text.lines()
        .take_while(|l| l.trim().is_empty() || l.trim().starts_with('#') || !l.contains(','))
        .find_map(|l| declared_provenance(l).and_then(|r| r.ok()))
}

/// Whether a measurement file is the Vera report's own data: its header
/// comment says "Transcribed from the Vera report" or that it was made "from
/// the report's published figures" (every bundled file from the report
/// does). Only then do texts compare with the report's numbers.
pub fn from_the_report(path: &Path) -> bool {
    use std::io::BufRead;
    // Only the header comments are read (a trace may be millions of rows), and
    // only from a regular file (a FIFO would block).
    let Ok(file) = std::fs::File::open(path) else {
        return false;
    };
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return false;
    }
    std::io::BufReader::new(file)
        .lines()
        .map_while(Result::ok)
        .take_while(|l| {
            l.trim_start_matches('\u{feff}')
                .trim_start()
                .starts_with('#')
        })
        .any(|l| {
            l.contains("Transcribed from the Vera report")
                || l.contains("from the report's published figures")
        })
}

#[derive(Debug, Clone)]
/// One data row of a CSV file, with its line number for errors.
pub struct Row {
    /// Physical line number (1-based) in the file.
    pub line: u64,
    pub cells: Vec<String>,
}

/// Read a whole file as text, mapping the I/O error to one that names the file.
/// Only regular files are read (a FIFO would block, a device never ends),
/// and at most [`ranges::caps::INPUT_BYTES`] of them.
pub(crate) fn read_text(path: &Path) -> Result<String, InputError> {
    use std::io::Read;
    let file = path.display().to_string();
    let path = &bundled_fallback(path);
    let unreadable = |source| InputError::Unreadable {
        file: file.clone(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(unreadable)?;
    let cap = ranges::caps::INPUT_BYTES;
    if !meta.is_file() {
        return Err(InputError::NotRegular { file });
    }
    if meta.len() > cap {
        return Err(InputError::TooLarge {
            file,
            bytes: meta.len(),
            cap,
        });
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(cap + 1).read_to_end(&mut bytes))
        .map_err(unreadable)?;
    if bytes.len() as u64 > cap {
        return Err(InputError::TooLarge {
            file,
            bytes: bytes.len() as u64,
            cap,
        });
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..offset]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        InputError::NotUtf8 { file, offset, line }
    })?;
    // Spreadsheet exports often start with a UTF-8 byte-order mark: it is not data.
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

impl Table {
    /// Read and parse a CSV file. `expected` lists the columns for error messages.
    pub fn read(path: &Path, expected: &str) -> Result<Table, InputError> {
        let text = read_text(path)?;
        Table::parse(&path.display().to_string(), &text, expected)
    }

    /// Parse CSV text; `file` is used in messages.
    pub fn parse(file: &str, text: &str, expected: &str) -> Result<Table, InputError> {
        Table::parse_with_header(file, text, expected, None)
    }

    /// [`Table::parse`] of a file without a header row, its columns named by
    /// `header` (`--columns`; `None`: the file's first row is the header).
    pub fn parse_with_header(
        file: &str,
        text: &str,
        expected: &str,
        header: Option<&[String]>,
    ) -> Result<Table, InputError> {
        let mut header: Option<(u64, Vec<String>)> = header.map(|h| (0, h.to_vec()));
        let mut rows = Vec::new();
        // Parse line by line through the csv crate so that every record keeps its
        // physical line number even with comment lines interleaved. Quoted cells
        // spanning lines are not used by any vera-rig format.
        let mut provenance = None;
        for (idx, raw) in text.lines().enumerate() {
            let line = idx as u64 + 1;
            let trimmed = raw.trim();
            if let Some(p) = declared_provenance(trimmed) {
                provenance = Some(p.map_err(|found| InputError::Provenance {
                    file: file.into(),
                    line,
                    found,
                })?);
                continue;
            }
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            // Plain lines (no quotes: every vera-rig format) are split directly;
            // a quoted line goes through the csv crate.
            let cells: Vec<String> = if !trimmed.contains('"') {
                trimmed.split(',').map(|c| c.trim().to_string()).collect()
            } else {
                let mut rdr = csv::ReaderBuilder::new()
                    .has_headers(false)
                    .trim(csv::Trim::All)
                    .from_reader(trimmed.as_bytes());
                let mut record = csv::StringRecord::new();
                if let Err(e) = rdr.read_record(&mut record) {
                    return Err(InputError::Csv {
                        file: file.into(),
                        line,
                        msg: e.to_string(),
                    });
                }
                record.iter().map(str::to_string).collect()
            };
            match &header {
                None => header = Some((line, cells)),
                Some((header_line, h)) => {
                    if *header_line == 0 && cells.len() != h.len() {
                        return Err(InputError::Rule {
                            file: file.into(),
                            line: line as usize,
                            msg: format!(
                                "the row has {} cells but --columns names {} ({})",
                                cells.len(),
                                h.len(),
                                expected
                            ),
                        });
                    }
                    if h.len() == 1 && h[0].contains(';') {
                        // A European spreadsheet's export: semicolons, decimal commas.
                        return Err(InputError::Semicolons {
                            file: file.into(),
                            line,
                            expected: expected.into(),
                        });
                    }
                    if cells.len() != h.len() {
                        return Err(InputError::Ragged {
                            file: file.into(),
                            line,
                            got: cells.len(),
                            want: h.len(),
                        });
                    }
                    rows.push(Row { line, cells });
                }
            }
        }
        let (header_line, header) = header.ok_or_else(|| InputError::Empty {
            file: file.into(),
            line: text.lines().count() as u64 + 1,
            expected: expected.into(),
        })?;
        Ok(Table {
            file: file.into(),
            header,
            header_line,
            rows,
            provenance,
        })
    }

    /// Index of a required column.
    pub fn column(&self, name: &str, expected: &str) -> Result<usize, InputError> {
        self.optional_column(name)
            .ok_or_else(|| InputError::MissingColumn {
                file: self.file.clone(),
                line: self.header_line,
                column: name.into(),
                found: self
                    .header
                    .iter()
                    .map(|h| format!("`{h}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                expected: format!("{expected}{}", self.missing_hint(name)),
            })
    }

    /// Why a column may be missing: a semicolon-separated file, or the same
    /// quantity with a unit suffix vera-rig does not know.
    fn missing_hint(&self, name: &str) -> String {
        if self.header.len() == 1 && self.header[0].contains(';') {
            return "; the file is separated by semicolons: vera-rig reads comma-separated CSV"
                .into();
        }
        if !self.header.is_empty() && self.header.iter().all(|h| h.trim().parse::<f64>().is_ok()) {
            return "; the first row is all numbers: no header row? Add one naming the columns"
                .into();
        }
        let stem = |s: &str| {
            s.rsplit_once('_')
                .map(|(a, _)| a.to_string())
                .unwrap_or_else(|| s.to_string())
        };
        let want = stem(name);
        match self.header.iter().find(|h| h.contains('_') && stem(h) == want && h.as_str() != name) {
            Some(other) => format!(
                "; `{other}` has a unit suffix vera-rig does not know: use `{name}` (SI inside, units only as the contract's suffixes)"
            ),
            None => String::new(),
        }
    }

    /// The index of column `name`, if the file has it.
    pub(crate) fn optional_column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// A finite number in row `r`, column `c`.
    pub fn number(&self, r: &Row, c: usize, expected: &str) -> Result<f64, InputError> {
        let cell = &r.cells[c];
        match cell.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(InputError::NotNumber {
                file: self.file.clone(),
                line: r.line,
                col: c + 1,
                column: self.header[c].clone(),
                cell: cell.clone(),
                expected: expected.into(),
            }),
        }
    }

    /// A number that must satisfy `ok`; `expected` says what is allowed.
    pub(crate) fn number_where(
        &self,
        r: &Row,
        c: usize,
        expected: &str,
        ok: impl Fn(f64) -> bool,
    ) -> Result<f64, InputError> {
        let v = self.number(r, c, expected)?;
        if ok(v) {
            Ok(v)
        } else {
            Err(self.bad_value(r, c, expected))
        }
    }

    /// A number inside the physical `range` of its kind ([`ranges`]).
    pub fn within(&self, r: &Row, c: usize, range: &ranges::Range) -> Result<f64, InputError> {
        self.number_where(r, c, &range.expected(), |v| range.contains(v))
    }

    /// The error for cell `c` of row `r`: what it holds and what was `expected`.
    pub(crate) fn bad_value(&self, r: &Row, c: usize, expected: &str) -> InputError {
        InputError::BadValue {
            file: self.file.clone(),
            line: r.line,
            col: c + 1,
            column: self.header[c].clone(),
            cell: format!("`{}`", r.cells[c]),
            expected: expected.into(),
        }
    }

    /// The error for a file with too little data (`what` says how much).
    pub(crate) fn too_few(&self, what: impl Into<String>) -> InputError {
        InputError::TooFew {
            file: self.file.clone(),
            what: what.into(),
        }
    }
}

/// The project this binary was built from: its bundled data and rigs, and the
/// tracked figures of `reports/`.
pub fn project_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled tracks, by name (`data/tracks/<name>.csv` of the project): a
/// list, not a directory listing, so a team's own track written there is not
/// taken for one of the project's.
pub const BUNDLED_TRACKS: [&str; 3] = ["ims", "lausitz", "nogaro"];

/// A bundled track's file.
fn bundled_track_file(name: &str) -> std::path::PathBuf {
    project_dir()
        .join("data/tracks")
        .join(name)
        .with_extension("csv")
}

/// A relative path under `data/` or `rigs/` that is not there from here but
/// is in the project: the project's file, so that the bundled data and the
/// defaults (`data/tracks/lausitz.csv`, `rigs/cg.json`, …) work from any
/// directory. Any other path is returned as it is.
pub fn bundled_fallback(path: &Path) -> std::path::PathBuf {
    let under_bundled = path.is_relative()
        && matches!(
            path.components().next(),
            Some(std::path::Component::Normal(c)) if c == "data" || c == "rigs"
        );
    if under_bundled && !path.exists() {
        let bundled = project_dir().join(path);
        if bundled.is_file() {
            return bundled;
        }
    }
    path.to_path_buf()
}

/// Whether `path` is one of the project's bundled tracks (the same file, by
/// identity): no command writes over one.
pub fn is_bundled_track(path: &Path) -> bool {
    BUNDLED_TRACKS
        .iter()
        .any(|name| crate::sheet::is_same_file(path, &bundled_track_file(name)))
}

/// The file a track argument names: the path itself (a bundled `data/…` path
/// from any directory, [`bundled_fallback`]), or, for a bare name (`nogaro`,
/// `lausitz`: no directory, no extension) that is not a file here, the
/// bundled track of that name; a bare name that is neither is refused,
/// listing the bundled ones.
pub fn resolve_track(path: &Path) -> Result<std::path::PathBuf, InputError> {
    let bare = path.components().count() == 1 && path.extension().is_none();
    if !bare || path.exists() {
        return Ok(bundled_fallback(path));
    }
    let name = path.to_string_lossy();
    if BUNDLED_TRACKS.contains(&name.as_ref()) {
        return Ok(bundled_track_file(&name));
    }
    Err(InputError::NoTrack {
        file: path.display().to_string(),
        bundled: bundled_tracks().join(", "),
    })
}

/// The names of the bundled tracks.
pub fn bundled_tracks() -> Vec<String> {
    BUNDLED_TRACKS.iter().map(|s| s.to_string()).collect()
}

/// Write `path` through a temporary file beside it (`.NAME.tmp.PID`) and a
/// rename (issue 31 item 6): a reader, or a kill, never sees half a file.
/// `write` fills the temporary file; on any error it is removed, and the
/// temporaries of killed runs for the same name are removed first.
pub fn replace_via_temp<E>(
    path: &Path,
    map_io: impl Fn(std::io::Error) -> E,
    write: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "output".into());
    let stem = format!(".{name}.tmp.");
    remove_dead_temporaries(dir, &stem);
    let tmp = dir.join(format!("{stem}{}", std::process::id()));
    let result = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(&map_io));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Remove the files `dir/<stem><PID>` whose process is gone (a killed run's
/// temporaries); a live process's are left alone. Where the process table
/// cannot be read (no `/proc`), nothing is removed.
pub fn remove_dead_temporaries(dir: &Path, stem: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.strip_prefix(stem)) else {
            continue;
        };
        if pid.parse::<u32>().is_ok() && !Path::new("/proc").join(pid).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Read a track file (`distance_m,altitude_m,radius_m,bank_deg`), or a
/// bundled track by name ([`resolve_track`]).
pub fn read_track(path: &Path) -> Result<crate::sim::track::Track, InputError> {
    let resolved = resolve_track(path)?;
    let path = resolved.as_path();
    // Read once: the table and its `# rules:` line come from the same text.
    let text = read_text(path)?;
    parse_track(path, &text)
}

/// A track from its text, as [`read_track`] reads the file `path` (named in
/// the errors; its stem is the track's name): what `track` reads back before
/// it writes one.
pub fn parse_track(path: &Path, text: &str) -> Result<crate::sim::track::Track, InputError> {
    const COLS: &str = "distance_m,altitude_m,radius_m,bank_deg";
    let text = text.to_string();
    let t = Table::parse(&path.display().to_string(), &text, COLS)?;
    let (cd, ca, cr, cb) = (
        t.column("distance_m", COLS)?,
        t.column("altitude_m", COLS)?,
        t.column("radius_m", COLS)?,
        t.column("bank_deg", COLS)?,
    );
    let mut rows = Vec::with_capacity(t.rows.len());
    for r in &t.rows {
        rows.push((
            t.within(r, cd, &ranges::TRACK_DISTANCE_M)?,
            t.within(r, ca, &ranges::ALTITUDE_M)?,
            t.within(r, cr, &ranges::CURVE_RADIUS_M)?,
            t.number_where(r, cb, "a bank angle in degrees between -45 and 45", |v| {
                v.abs() <= 45.0
            })?,
            r.line,
        ));
    }
    // A grade no road has (the steepest public streets are about 35 %): a
    // mistyped altitude, refused where it is rather than raced as a wall.
    for w in rows.windows(2) {
        let (a, b) = (w[0], w[1]);
        let grade = (b.1 - a.1) / (b.0 - a.0);
        if b.0 > a.0 && grade.abs() > ranges::TRACK_GRADE_MAX {
            return Err(InputError::Rule {
                file: t.file.clone(),
                line: b.4 as usize,
                msg: format!(
                    "altitude {} m after {} m at distance {} m: a grade of {:+.0} % from the row before; expected at most {:.0} % (a road, not a wall: is the altitude mistyped?)",
                    b.1,
                    a.1,
                    b.0,
                    grade * 100.0,
                    ranges::TRACK_GRADE_MAX * 100.0
                ),
            });
        }
    }
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut track =
        crate::sim::track::Track::new(&name, &rows).map_err(|e| InputError::TooFew {
            file: t.file.clone(),
            what: format!("{e}"),
        })?;
    track.file = Some(t.file.clone());
    if let Some(rule) = track_rules(path, &text)? {
        track.min_mean_kmh = rule;
    }
    if let Some(plane) = track_plane(&t, path, &text)? {
        track = track.with_plane(plane);
    }
    if let Some(c) = t.optional_column("curvature_se") {
        let mut se = Vec::with_capacity(t.rows.len());
        for r in &t.rows {
            se.push(t.number_where(
                r,
                c,
                "a curvature standard error of 0 to 1 per metre",
                |v| (0.0..=1.0).contains(&v),
            )?);
        }
        track.curvature_se = Some(se);
    }
    Ok(track)
}

/// A track file's optional plane: `x_m,y_m` per row (with optional
/// `width_m`) and its `# origin: lat_deg=…, lon_deg=…` line.
fn track_plane(
    t: &Table,
    path: &Path,
    text: &str,
) -> Result<Option<crate::sim::track::Plane>, InputError> {
    let (Some(cx), Some(cy)) = (t.optional_column("x_m"), t.optional_column("y_m")) else {
        return Ok(None);
    };
    let cw = t.optional_column("width_m");
    let mut xy = Vec::with_capacity(t.rows.len());
    let mut width = f64::INFINITY;
    for r in &t.rows {
        xy.push([t.number(r, cx, "metres")?, t.number(r, cy, "metres")?]);
        if let Some(c) = cw {
            width = width.min(t.number_where(r, c, "a track width of 1 to 100 m", |w| {
                (1.0..=100.0).contains(&w)
            })?);
        }
    }
    Ok(Some(crate::sim::track::Plane {
        xy,
        origin: track_origin(path, text)?,
        width_m: if cw.is_some() {
            width
        } else {
            crate::sim::track::ASSUMED_WIDTH_M
        },
        width_given: cw.is_some(),
    }))
}

/// The comment line `# origin: lat_deg=X, lon_deg=Y` of a track built from
/// GPS: the latitude and longitude its `x_m = y_m = 0` stands for.
fn track_origin(path: &Path, text: &str) -> Result<Option<[f64; 2]>, InputError> {
    if let Some((line, origin)) = comment_directives(text, "origin:").next() {
        let bad = || InputError::Rule {
            file: path.display().to_string(),
            line,
            msg: format!(
                "`{}`: expected origin: lat_deg=<degrees>, lon_deg=<degrees>",
                origin.trim()
            ),
        };
        let mut lat_lon = [f64::NAN; 2];
        for part in origin.split(',').map(str::trim) {
            let (key, v) = part.split_once('=').ok_or_else(bad)?;
            let v: f64 = v
                .split_whitespace()
                .next()
                .and_then(|v| v.parse().ok())
                .ok_or_else(bad)?;
            match key.trim() {
                "lat_deg" if v.abs() <= 90.0 => lat_lon[0] = v,
                "lon_deg" if v.abs() <= 180.0 => lat_lon[1] = v,
                _ => return Err(bad()),
            }
        }
        if lat_lon.iter().any(|v| v.is_nan()) {
            return Err(bad());
        }
        return Ok(Some(lat_lon));
    }
    Ok(None)
}

/// The comment lines `# KEY…` of a file's text: (line number, 1-based; what
/// follows `key`), in order.
fn comment_directives<'a>(
    text: &'a str,
    key: &'a str,
) -> impl Iterator<Item = (usize, &'a str)> + 'a {
    text.lines().enumerate().filter_map(move |(i, line)| {
        let rest = line.trim_start().strip_prefix('#')?.trim();
        Some((i + 1, rest.strip_prefix(key)?))
    })
}

/// The event's rule in a track file: a comment line `# rules: min_mean_kmh=X`
/// (X between 1 and 100 km/h). `None` without such a line.
fn track_rules(path: &Path, text: &str) -> Result<Option<f64>, InputError> {
    let mut found = None;
    for (line, rules) in comment_directives(text, "rules:") {
        let bad = |msg: String| InputError::Rule {
            file: path.display().to_string(),
            line,
            msg,
        };
        for rule in rules.split(',').map(str::trim).filter(|r| !r.is_empty()) {
            let Some(("min_mean_kmh", v)) = rule.split_once('=') else {
                return Err(bad(format!(
                    "`{rule}`: the rules a track file may set are min_mean_kmh=<km/h>"
                )));
            };
            let x: f64 = v
                .trim()
                .parse()
                .map_err(|_| bad(format!("`{rule}`: expected min_mean_kmh=<km/h>")))?;
            if !(1.0..=100.0).contains(&x) {
                return Err(bad(format!(
                    "`{rule}`: expected a least mean speed between 1 and 100 km/h"
                )));
            }
            found = Some(x);
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square lap of 400 m heading north from (0, 0), its rows in a plane.
    fn square(origin: &str) -> String {
        let mut s =
            format!("# a square\n{origin}distance_m,altitude_m,radius_m,bank_deg,x_m,y_m\n");
        let corners = [
            [0.0, 0.0],
            [0.0, 100.0],
            [-100.0, 100.0],
            [-100.0, 0.0],
            [0.0, 0.0],
        ];
        for (i, c) in corners.iter().enumerate() {
            s.push_str(&format!("{},0,0,0,{},{}\n", 100 * i, c[0], c[1]));
        }
        s
    }

    #[test]
    fn a_track_in_a_plane_reads_its_origin_and_heads_from_plus_x() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sq.csv");
        std::fs::write(&p, square("# origin: lat_deg=45.5, lon_deg=-7.25\n")).unwrap();
        let t = read_track(&p).unwrap();
        let plane = t.plane.as_ref().unwrap();
        assert_eq!(plane.origin, Some([45.5, -7.25]));
        assert_eq!(plane.xy[1], [0.0, 100.0]);
        assert!(!plane.width_given);
        // The first leg runs along +y: heading 90° from the plane's +x axis.
        assert!((t.at(50.0, 0).heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // Without x_m, y_m the heading counts from the start direction.
        std::fs::write(
            &p,
            "distance_m,altitude_m,radius_m,bank_deg\n0,0,0,0\n100,0,0,0\n200,0,0,0\n",
        )
        .unwrap();
        assert_eq!(read_track(&p).unwrap().at(50.0, 0).heading_rad, 0.0);
        // A malformed origin names its line.
        std::fs::write(&p, square("# origin: lat_deg=95, lon_deg=7\n")).unwrap();
        let e = read_track(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("lat_deg=<degrees>"),
            "{e}"
        );
    }

    #[test]
    fn a_declared_provenance_is_read_and_a_wrong_one_names_its_line() {
        let t = Table::parse(
            "x.csv",
            "# SYNTHETIC\n# provenance: Synthetic\na,b\n1,2\n",
            "a,b",
        )
        .unwrap();
        assert_eq!(t.provenance.as_deref(), Some("synthetic"));
        assert!(Table::parse("x.csv", "a,b\n1,2\n", "a,b")
            .unwrap()
            .provenance
            .is_none());
        let e = Table::parse(
            "x.csv",
            "# note\n# provenance: simulated\na,b\n1,2\n",
            "a,b",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("x.csv, line 2") && e.contains("measured, reconstructed or synthetic"),
            "{e}"
        );
    }

    #[test]
    fn line_numbers_count_comments() {
        let t = Table::parse("x.csv", "# note\na,b\n# mid\n1,2\n\n3,4\n", "a,b").unwrap();
        assert_eq!(t.header_line, 2);
        assert_eq!(t.rows[0].line, 4);
        assert_eq!(t.rows[1].line, 6);
    }

    #[test]
    fn non_numeric_cell_names_line_and_column() {
        let t = Table::parse("x.csv", "a,b\n1,nine\n", "a,b").unwrap();
        let e = t.number(&t.rows[0], 1, "a count").unwrap_err().to_string();
        assert!(e.contains("x.csv, line 2, column 2 (`b`)"), "{e}");
        assert!(e.contains("`nine`"), "{e}");
    }

    #[test]
    fn non_finite_is_rejected() {
        let t = Table::parse("x.csv", "a\nNaN\ninf\n", "a").unwrap();
        assert!(t.number(&t.rows[0], 0, "x").is_err());
        assert!(t.number(&t.rows[1], 0, "x").is_err());
    }

    #[test]
    fn missing_column_lists_header() {
        let t = Table::parse("x.csv", "a,b\n1,2\n", "a,b,c").unwrap();
        let e = t.column("c", "a,b,c").unwrap_err().to_string();
        assert!(
            e.contains("missing column `c`") && e.contains("line 1"),
            "{e}"
        );
    }

    #[test]
    fn ragged_row_is_rejected() {
        let e = Table::parse("x.csv", "a,b\n1\n", "a,b")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
