"""Object assets: `grit assets` builds sets (build.py), `objectset.load_object_set` reads them."""
