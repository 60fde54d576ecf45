//! A samples table read one column at a time, so that the statistics of a large run never hold
//! the whole table in memory: either a [`DataFrame`] already in memory (tests, small tables) or a
//! Parquet file scanned lazily (polars reads only the columns, and with a controller filter only
//! the rows, that a query names).
//!
//! At 10^7 rows one f64 column is 80 MB (160 MB as `Option<f64>`); the statistics built on this
//! (summary, sensitivity, requirement checks, the shifts of the failure table) hold a few columns
//! at a time, never the table.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::frame::columns;

/// Where a samples table lives.
#[derive(Clone)]
pub enum SampleTable {
    /// In memory.
    Frame(DataFrame),
    /// A Parquet file, read column by column.
    Parquet { path: PathBuf, height: usize },
}

impl SampleTable {
    /// A table in memory.
    pub fn frame(df: DataFrame) -> Self {
        SampleTable::Frame(df)
    }

    /// A table in a Parquet file (its row count is read from the file's metadata).
    pub fn parquet(path: &Path) -> PolarsResult<Self> {
        let height = scan(path)?
            .select([len().cast(DataType::UInt64).alias("n")])
            .collect()?
            .column("n")?
            .u64()?
            .get(0)
            .unwrap_or(0) as usize;
        Ok(SampleTable::Parquet {
            path: path.to_path_buf(),
            height,
        })
    }

    /// The table as a lazy query (cheap: a frame is shared, a file is scanned when collected).
    pub fn lazy(&self) -> PolarsResult<LazyFrame> {
        match self {
            SampleTable::Frame(df) => Ok(df.clone().lazy()),
            SampleTable::Parquet { path, .. } => scan(path),
        }
    }

    /// Rows (all controllers).
    pub fn height(&self) -> usize {
        match self {
            SampleTable::Frame(df) => df.height(),
            SampleTable::Parquet { height, .. } => *height,
        }
    }

    /// Column names, in table order.
    pub fn names(&self) -> PolarsResult<Vec<String>> {
        match self {
            SampleTable::Frame(df) => Ok(df
                .get_column_names()
                .into_iter()
                .map(|s| s.to_string())
                .collect()),
            SampleTable::Parquet { .. } => Ok(self
                .lazy()?
                .collect_schema()?
                .iter_names()
                .map(|s| s.to_string())
                .collect()),
        }
    }

    /// The sampled quantities (the `q:` columns, without the prefix), in table order.
    pub fn quantities(&self) -> PolarsResult<Vec<String>> {
        Ok(self
            .names()?
            .iter()
            .filter_map(|c| columns::quantity_name(c).map(str::to_string))
            .collect())
    }

    /// The rows of `controller` with only the columns `names`, in table order.
    pub fn select_of(&self, controller: &str, names: &[&str]) -> PolarsResult<DataFrame> {
        self.lazy()?
            .filter(
                col(columns::CONTROLLER)
                    .strict_cast(DataType::String)
                    .eq(lit(controller)),
            )
            .select(names.iter().map(|n| col(*n)).collect::<Vec<_>>())
            .collect()
    }

    /// Column `name` of the rows of `controller`, in table order, cast strictly to f64.
    pub fn f64_of(&self, controller: &str, name: &str) -> PolarsResult<Vec<Option<f64>>> {
        let df = self.select_of(controller, &[name])?;
        let c = df.column(name)?.strict_cast(&DataType::Float64)?;
        Ok(c.f64()?.iter().collect())
    }

    /// Column `name` of the rows of `controller`, in table order, as strings.
    pub fn str_of(&self, controller: &str, name: &str) -> PolarsResult<Vec<Option<String>>> {
        let df = self.select_of(controller, &[name])?;
        let c = df.column(name)?.strict_cast(&DataType::String)?;
        Ok(c.str()?.iter().map(|v| v.map(str::to_string)).collect())
    }
}

fn scan(path: &Path) -> PolarsResult<LazyFrame> {
    let p = path
        .to_str()
        .ok_or_else(|| polars_err!(ComputeError: "path {} is not valid UTF-8", path.display()))?;
    LazyFrame::scan_parquet(PlRefPath::new(p), ScanArgsParquet::default())
}
