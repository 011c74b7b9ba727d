//! The renderer: camera and software rasterizer (issue 3).
