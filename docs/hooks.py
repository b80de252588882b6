"""A MkDocs hook (mkdocs.yml): pages link the benchmarks' pictures where they are in the
repository, ``../benchmarks/NAME.png`` (so that the link works where Markdown is read
from the repository); the site takes each such picture in as ``benchmarks/NAME.png`` and
the page's link with it."""
from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(\.\./(benchmarks/[\w.-]+\.png)\)")


def on_files(files, config):
    for picture in sorted((ROOT / "benchmarks").glob("*.png")):
        files.append(File(f"benchmarks/{picture.name}", src_dir=str(ROOT),
                          dest_dir=config["site_dir"],
                          use_directory_urls=config["use_directory_urls"]))
    return files


def on_page_markdown(markdown, page, config, files):
    depth = page.file.src_uri.count("/")            # a page in a folder of docs/
    return LINK.sub(lambda m: "](" + "../" * depth + m[1] + ")", markdown)
