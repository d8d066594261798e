"""The house rules that a reader of the tree relies on: every LeafSystem is in a file of
its own under ``drake_dcm/systems/``, and nothing in the repository points outside it."""
import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_dcm"


def _leaf_system_classes():
    """(file, class name) of every class of the package deriving from LeafSystem, through
    any chain of the package's own classes (mixins included)."""
    bases, where = {}, {}
    for f in PACKAGE.rglob("*.py"):
        if "lcmtypes" in f.parts:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ClassDef):
                names = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases}
                bases[node.name] = names
                where.setdefault(node.name, []).append(f)

    def is_leaf(name, seen=()):
        if name == "LeafSystem":
            return True
        return any(is_leaf(b, seen + (name,)) for b in bases.get(name, ()) if b not in seen)
    return [(f, name) for name in bases if name != "LeafSystem" and is_leaf(name)
            for f in where[name]]


def test_every_leaf_system_has_a_file_of_its_own_under_systems():
    found = _leaf_system_classes()
    assert len(found) >= 15, found          # the walk finds the systems at all
    outside = [f"{f.relative_to(ROOT)}: {name}" for f, name in found
               if PACKAGE / "systems" not in f.parents]
    assert not outside, f"LeafSystems outside drake_dcm/systems/: {outside}"
    per_file = {}
    for f, name in found:
        per_file.setdefault(f, []).append(name)
    crowded = {str(f.relative_to(ROOT)): n for f, n in per_file.items() if len(n) > 1}
    assert not crowded, f"files with more than one LeafSystem: {crowded}"


def test_nothing_in_the_repository_cites_files_outside_it():
    offenders = []
    for f in ROOT.rglob("*"):
        rel = f.relative_to(ROOT).parts
        if not f.is_file() or any(p.startswith(".") and p != ".ci" for p in rel) \
                or "__pycache__" in rel or "mutants" in rel or "egg-info" in str(f) \
                or f.suffix not in (".py", ".md", ".yaml", ".toml", ".sh", ""):
            continue
        try:
            text = f.read_text()
        except UnicodeDecodeError:
            continue
        if f == pathlib.Path(__file__).resolve():
            continue
        for needle in ("../shared", "shared/ARCHITECTURE", "/work/"):
            if needle in text:
                offenders.append(f"{f.relative_to(ROOT)}: {needle}")
    assert not offenders, offenders
