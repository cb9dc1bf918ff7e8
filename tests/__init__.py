"""The test suite (a package, so that `tests.<helper>` imports resolve here and not to a `tests` package some
dependency installs into site-packages)."""
