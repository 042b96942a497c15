//! FoldMold's geometry, pure and synchronous: a mesh goes in, a [`pattern::Pattern`] comes out.
#![deny(missing_docs)]

pub mod export;
pub mod pattern;
pub mod plan;
pub mod settings;
pub mod text;
