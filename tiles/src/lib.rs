//! Joinery tile designs (SVG files in this folder), read by `foldmold-core`.
