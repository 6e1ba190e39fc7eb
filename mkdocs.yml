# The documentation site: `mkdocs build --strict` (offline: no font, script or inventory is fetched).
site_name: powergrasp
site_description: Analysis and control of power grasps (A. Bicchi's method) from a URDF and a YAML file of contacts
docs_dir: docs
site_dir: site
use_directory_urls: false  # the offline plugin: the site opens from disk (file://)

theme:
  name: material
  font: false  # no Google Fonts request (the system fonts are used)
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: teal
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      primary: teal
      toggle: {icon: material/brightness-4, name: Light mode}

extra:
  # The offline plugin's search shim, vendored (iframe-worker 1.0.4, MIT, docs/assets/iframe-worker/LICENSE):
  # otherwise the plugin adds it from unpkg.com and the pages would fetch it when read.
  polyfills:
    - assets/iframe-worker/shim.js
  generator: false  # no "Made with Material" link in the footer

plugins:
  - search
  - offline
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src, cli]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false  # "a, b: ..." lines document two parameters at once
              warn_missing_types: false   # the signature carries the types where the code has them
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - def_list
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true  # turned into MathML at build time by docs/_hooks/powergrasp_docs.py (no MathJax download)
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

hooks:
  - docs/_hooks/powergrasp_docs.py

exclude_docs: |
  _hooks/
  generated/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The contacts file: contacts-file.md
  - Commands:
      - Overview: commands/index.md
      - analyze: commands/analyze.md
      - optimize: commands/optimize.md
      - simulate: commands/simulate.md
      - view: commands/view.md
      - contacts: commands/contacts.md
      - Line and patch contacts: line-contacts.md
      - models: commands/models.md
  - Theory:
      - The method: theory.md
      - How the code reads the paper: paper-notes.md
      - Contact models: contact-models.md
  - Bundled examples: examples.md
  - Python: python.md
  - Kernel backends: backends.md
  - Benchmarks: benchmarks.md
  - Troubleshooting: troubleshooting.md
  - Development: development.md
  - API reference: api.md
