site_name: warpcam
site_description: Fast, exact batch projection through the camera matrix P = K R [I | −C]
repo_url: https://github.com/warpcam/warpcam
edit_uri: ""
strict: true
docs_dir: docs
site_dir: site

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

hooks:
  - docs/hooks/generate.py

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/hooks/griffe_rst.py:RstToMarkdown
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Guide:
      - Installing (Pythons, Blender versions, wheel, add-on): install.md
      - Camera model and conventions: conventions.md
      - Where the seed paper is wrong: seed-paper.md
      - "Stars, attitudes, terrain": stars-terrain.md
      - "Navigation: attitude, position, resection": nav.md
      - Engine and precision: engine.md
      - Performance: performance.md
      - "Scale: indexes, tiles, Dask": scale.md
      - Blender add-on: blender.md
      - File formats: file-formats.md
      - "Camera formats: COLMAP, NeRF, OpenCV, BOP": formats.md
      - Render comparison: compare.md
      - Command line: cli.md
      - Architecture: architecture.md
  - API:
      - warpcam.geometry: api/geometry.md
      - warpcam.io: api/io.md
      - warpcam.engine: api/engine.md
      - warpcam.data: api/data.md
      - warpcam.render: api/render.md
      - warpcam.terrain: api/terrain.md
      - warpcam.compare: api/compare.md
      - warpcam.nav: api/nav.md
      - warpcam.index: api/spatial-index.md
      - warpcam.dask: api/dask.md
      - warpcam.demo: api/demo.md
exclude_docs: |
  hooks/
