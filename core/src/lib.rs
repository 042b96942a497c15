//! FoldMold's geometry, pure and synchronous: a mesh goes in, a [`pattern::Pattern`] comes out.
//!
//! The flow: [`mesh`] imports and cleans a mesh file's bytes; [`unfold`] splits the surface into islands that
//! lie flat without overlap; [`shape`] turns islands into cuttable shapes with glue tabs ([`tabs`]) and fold
//! scores; [`layout`] packs them onto sheets; [`generate`] does all of it and assembles the
//! [`pattern::Pattern`]. [`plan`] orders a pattern's paths for a cutter.
#![deny(missing_docs)]

pub mod export;
pub mod fast_hash;
pub mod geom;
pub mod hairline;
pub mod joinery;
pub mod layout;
pub mod material;
pub mod mesh;
pub mod notch;
pub mod pattern;
pub mod plan;
pub mod primitives;
pub mod ribs;
pub mod rings;
pub mod settings;
pub mod shape;
pub mod snap;
pub mod tabs;
pub mod text;
pub mod unfold;
pub mod validate;

mod assemble;

pub use assemble::{
    generate, generate_from_mesh, generate_from_mesh_with, generate_with_tiles, Error, Generated,
    Report,
};
