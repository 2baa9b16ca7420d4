//! One module per subcommand.
pub mod demo;
pub mod design;
pub mod detect;
pub mod eval;
pub mod figure1;
pub mod profile;
pub mod scenes;
