"""Robot models shipped with drake_dcm (their descriptions: ``drake_dcm/config/robots``)."""
from pathlib import Path


def humanoid_sdf_path() -> str:
    """Absolute path of the shipped 90 kg humanoid SDF (``humanoid.sdf``)."""
    return str(Path(__file__).resolve().parent / "humanoid.sdf")
