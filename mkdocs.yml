site_name: DFSU Kitchen
site_description: Functional scene understanding in a simulated kitchen, seen from Baxter's head.
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Architecture and contracts: architecture.md
  - Scenes and datasets: datasets.md
  - The paper's experiment: reproduce.md
  - The paper's detector: paper-detector.md
  - The learned detector: learned-detector.md
  - Real photos and transfer: real-photos.md
  - Environments: environments.md
  - The benchmark, 1.2: benchmark.md
  - Leaderboard: leaderboard.md
  - Speed benchmarks: benchmarks.md
  - API: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            members_order: source
            heading_level: 3
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
