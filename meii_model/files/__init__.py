"""Users' files, safely: the layer under every other package.

- :mod:`.output`: every output file written atomically (a temporary file beside the target,
  fsync, rename), never through a link, onto a device or over an input; ``-`` is stdout;
- :mod:`.output_folder`: a whole folder (a build, a coupled model) put in place under a
  lock, replacing only what this tool wrote;
- :mod:`.reading`: inputs read safely (regular files only, bounded size and depth, paths
  kept inside their folder);
- :mod:`.csv_input`: what the CSV readers share (decoding, header, units, one-line errors);
- :mod:`.pipeline`: a producer of byte chunks run one step ahead of its writer;
- :mod:`.resources`: the package's own data (the JSON Schemas in ``schemas/``, the example
  inputs in ``examples/``).

May import: ``meii_model.errors`` and the standard library (and numpy); nothing else of
the project, so that every stage above can use it.
"""
