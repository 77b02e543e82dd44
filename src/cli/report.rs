//! `demae report RUN_DIR`: `report.md` and the self-contained `report.html` of a finished run.

use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ReportArgs {
    /// Run folder: a single-pressure folder (with summary.json) or a multi-pressure one (with
    /// cp0.5, cp2, ... sub-folders).
    pub run_dir: PathBuf,
    /// Lab results file in the form of Table 1 (`specimen,sigma3_mpa,q_peak_mpa,e_gpa,nu`).
    /// Default: the one the run's scene named.
    #[arg(long)]
    pub lab: Option<PathBuf>,
}

pub fn run(a: &ReportArgs) -> anyhow::Result<()> {
    let files = demae::output::report::write_report(&a.run_dir, a.lab.as_deref())?;
    println!("{}", files.html.display());
    println!("{}", files.markdown.display());
    Ok(())
}
