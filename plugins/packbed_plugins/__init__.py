"""packbed's built-in force and analyser plugins, registered through the same hooks as third-party ones."""
