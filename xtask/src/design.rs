//! `design`: every `[designs.NAME]` of a config, written as one JSON file.

use std::path::Path;
use std::process::ExitCode;

use phs_pipeline::io::write_json;
use phs_pipeline::records::DesignsFile;

use crate::common::{design_options, load};
use crate::error::CliError;

pub(crate) fn cmd_design(config: &Path, out: &Path) -> Result<ExitCode, CliError> {
    let setup = load(config)?;
    let set = setup.design_all(&design_options(None));
    write_json(out, &DesignsFile::of(&set))?;
    let mut code = ExitCode::SUCCESS;
    // An observer that no design uses is still designed; its failure is reported too.
    let used: std::collections::BTreeSet<&str> = setup
        .loaded
        .config
        .designs
        .values()
        .map(|d| d.observer.as_str())
        .collect();
    for (k, o) in &set.observers {
        if let (Err(e), false) = (o, used.contains(k.as_str())) {
            eprintln!("observer {k}: FAILED: {e}");
            code = ExitCode::from(2);
        }
    }
    for (k, d) in &set.designs {
        match d {
            Ok(d) => println!(
                "{k}: certified (solver {:?}, {:.2} s){}",
                d.record.solver.status,
                d.record.solver.seconds,
                d.params
                    .relax
                    .map(|r| format!(", relax t = {:.4}", r.t_used))
                    .unwrap_or_default()
            ),
            Err(e) => {
                eprintln!("{k}: FAILED: {e}");
                code = ExitCode::from(2);
            }
        }
    }
    println!("wrote {}", out.display());
    Ok(code)
}
