# dragbench's documentation: `mkdocs build --strict` (tests/test_docs.py builds it so), `mkdocs serve` to preview.
site_name: dragbench
site_description: Cross-checks DEM engines on the drag on a spherical intruder in a granular bed
docs_dir: docs
strict: true
theme:
  name: mkdocs
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/checks_reference.py
  - docs/hooks/api_reference.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
validation:
  links:
    absolute_links: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - User guide:
      - Scene files: guide/scene-files.md
      - The command line: guide/cli.md
      - Engines and contact-model options: guide/engines.md
      - Statistics and verdicts: guide/statistics.md
      - What accuracy costs: guide/cost.md
      - The campaign: guide/campaign.md
      - The campaign on a Slurm site: guide/slurm.md
      - Writing a plug-in engine: guide/plugin-engine.md
      - Certifying an engine: guide/certify.md
  - Checks reference: checks.md
  - Python API: api.md
