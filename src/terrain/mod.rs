//! Renderers that read a heightfield as the function z(x, y) it is, instead of as
//! triangles (docs/design.md §7): [`plan`], the image-space kernel for plan views.
//! They shade with the same definitions as the ray caster ([`crate::shade`]) at the
//! same positions, so they agree with it.

pub mod plan;
