"""One procedural shape builder per family of waste categories (build frame, see `shape_build`)."""
