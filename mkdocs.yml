# flexmech documentation: `make docs` builds it into site/, `make docs-serve` serves it locally.
site_name: flexmech
site_description: Planar mechanisms with structurally flexible links (after K.-S. Cho, McGill 1995)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs          # the theme shipped with MkDocs: no further dependency

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides: how-to.md
  - Theory: theory.md
  - Design model and plant: plants.md
  - Damping: damping.md
  - Viewer: viewer.md
  - Result files: results.md
  - Sampling: sampling.md
  - Where each equation lives: equations.md
  - API reference: api.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      # The docs show the examples CI runs (tests/test_docs.py): included, never copied.
      base_path: [examples, .]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            heading_level: 3
