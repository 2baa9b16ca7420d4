//! `vcane scenes`: list the built-in scenes.

use anyhow::Result;
use clap::Args;
use vcane_sim::library;

/// List the built-in scenes with a one-line description each.
#[derive(Args)]
pub struct ScenesArgs {
    /// Print this scene's TOML source instead of the list (a starting point for your own).
    #[arg(long, value_name = "NAME")]
    show: Option<String>,
}

pub fn run(a: ScenesArgs) -> Result<()> {
    if let Some(name) = a.show {
        library::builtin(&name)?;
        print!("{}", library::source(&name).unwrap_or_default());
        return Ok(());
    }
    for name in library::names() {
        let s = library::builtin(name)?;
        println!("{:<14} {}", name, s.description);
    }
    Ok(())
}
