"""The VS Code extension of the rule language: its files, and a package to install (``.vsix``).

The extension has no code: the language `rulec` for `.rules` files, its TextMate grammar (from
:mod:`rulec.syntax.highlight`) and its comment and bracket rules. ``editors/vscode/`` holds these
files as this module writes them::

    python -m rulec.syntax.vscode editors/vscode          # write the extension's files
    python -m rulec.syntax.vscode --vsix rulec.vsix       # write the package, for
    code --install-extension rulec.vsix                   # (no network needed)
"""

from __future__ import annotations

import argparse
import json
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

from rulec import __version__
from rulec.syntax.highlight import textmate_grammar

NAME, PUBLISHER, ENGINE = "rulec-language", "rulec", "^1.60.0"
DESCRIPTION = "Syntax highlighting, comments and brackets for rulec's rule language (.rules files)"


def package_json() -> dict[str, Any]:
    return {
        "name": NAME,
        "displayName": "rulec rule language",
        "description": DESCRIPTION,
        "version": __version__,
        "publisher": PUBLISHER,
        "license": "MIT",
        "engines": {"vscode": ENGINE},
        "categories": ["Programming Languages"],
        "contributes": {
            "languages": [
                {
                    "id": "rulec",
                    "aliases": ["rulec", "Rules"],
                    "extensions": [".rules"],
                    "configuration": "./language-configuration.json",
                }
            ],
            "grammars": [
                {
                    "language": "rulec",
                    "scopeName": "source.rulec",
                    "path": "./syntaxes/rulec.tmLanguage.json",
                }
            ],
        },
    }


def language_configuration() -> dict[str, Any]:
    return {
        "comments": {"lineComment": "#"},
        "brackets": [["{", "}"], ["(", ")"]],
        "autoClosingPairs": [
            {"open": "{", "close": "}"},
            {"open": "(", "close": ")"},
            {"open": '"', "close": '"', "notIn": ["string", "comment"]},
        ],
        "surroundingPairs": [["{", "}"], ["(", ")"], ['"', '"']],
        # a line that opens a block it does not close (a comment may follow), and a `}`
        "indentationRules": {
            "increaseIndentPattern": r"^[^#]*\{[^}#]*(#.*)?$",
            "decreaseIndentPattern": r"^\s*\}",
        },
        "wordPattern": r"[A-Za-z_][A-Za-z0-9_]*|[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?",
    }


def files() -> dict[str, str]:
    """The extension's files: path in the extension → text."""
    return {
        "package.json": _json(package_json()),
        "language-configuration.json": _json(language_configuration()),
        "syntaxes/rulec.tmLanguage.json": _json(textmate_grammar()),
    }


def _json(data: Any) -> str:
    return json.dumps(data, indent=2) + "\n"


def _manifest() -> str:
    """The package's `extension.vsixmanifest`, as `vsce package` writes it for this extension."""
    p = package_json()
    language = p["contributes"]["languages"][0]
    tags = ",".join([*language["aliases"], "__ext_" + language["extensions"][0].lstrip(".")])
    properties = {
        "Microsoft.VisualStudio.Code.Engine": ENGINE,
        "Microsoft.VisualStudio.Code.ExtensionDependencies": "",
        "Microsoft.VisualStudio.Code.ExtensionPack": "",
        "Microsoft.VisualStudio.Code.ExtensionKind": "ui,workspace,web",
        "Microsoft.VisualStudio.Code.LocalizedLanguages": "",
        "Microsoft.VisualStudio.Code.EnabledApiProposals": "",
        "Microsoft.VisualStudio.Services.GitHubFlavoredMarkdown": "true",
        "Microsoft.VisualStudio.Services.Content.Pricing": "Free",
    }
    entities = {'"': "&quot;", "'": "&apos;"}
    shown = "\n".join(
        f'        <Property Id="{k}" Value="{escape(v, entities)}" />'
        for k, v in properties.items()
    )
    return f"""<?xml version="1.0" encoding="utf-8"?>
<PackageManifest Version="2.0.0" xmlns="http://schemas.microsoft.com/developer/vsx-schema/2011" \
xmlns:d="http://schemas.microsoft.com/developer/vsx-schema-design/2011">
  <Metadata>
    <Identity Language="en-US" Id="{NAME}" Version="{p["version"]}" Publisher="{PUBLISHER}" />
    <DisplayName>{escape(p["displayName"], entities)}</DisplayName>
    <Description xml:space="preserve">{escape(p["description"], entities)}</Description>
    <Tags>{escape(tags + ",__web_extension", entities)}</Tags>
    <Categories>{escape(",".join(p["categories"]), entities)}</Categories>
    <GalleryFlags>Public</GalleryFlags>
    <Properties>
{shown}
    </Properties>
  </Metadata>
  <Installation>
    <InstallationTarget Id="Microsoft.VisualStudio.Code" />
  </Installation>
  <Dependencies />
  <Assets>
    <Asset Type="Microsoft.VisualStudio.Code.Manifest" Path="extension/package.json" \
Addressable="true" />
  </Assets>
</PackageManifest>
"""


_CONTENT_TYPES = """<?xml version="1.0" encoding="utf-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">\
<Default Extension=".json" ContentType="application/json"/>\
<Default Extension=".vsixmanifest" ContentType="text/xml"/></Types>
"""


def write_vsix(out: Path) -> None:
    """The extension as a package that `code --install-extension` installs; the same bytes each
    time."""
    entries = {
        "extension.vsixmanifest": _manifest(),
        "[Content_Types].xml": _CONTENT_TYPES,
        **{f"extension/{name}": text for name, text in files().items()},
    }
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, text in entries.items():
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, text.encode("utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rulec.syntax.vscode", description=__doc__)
    p.add_argument("folder", nargs="?", help="write the extension's files into this folder")
    p.add_argument("--vsix", metavar="FILE", help="write the extension as a package")
    args = p.parse_args(argv)
    if not args.folder and not args.vsix:
        p.error("give a folder, --vsix FILE or both")
    try:
        if args.folder:
            for name, text in files().items():
                target = Path(args.folder) / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(text, encoding="utf-8")
        if args.vsix:
            write_vsix(Path(args.vsix))
    except OSError as e:
        print(f"rulec: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
