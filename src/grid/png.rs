//! PNG pictures of grids and overlays of several grids, for people to look at.
// PLACEHOLDER: being written (helper).
