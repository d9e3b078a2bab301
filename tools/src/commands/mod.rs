//! One module per toolbox command. A command module has `Args` (its `clap::Args`) and
//! `run(args) -> Result<serde_json::Value, ToolError>`
//! (`reproduce` answers Markdown instead: its `run` gives the text and whether every row holds).
pub mod allocate;
pub mod contours;
pub mod design_controller;
pub mod force_closure;
pub mod regrasp;
pub mod reproduce;
pub mod simulate_contact;
pub mod simulate_grasp;
pub mod track;
