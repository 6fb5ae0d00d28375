"""Where the project's data files are (the ``urdf/`` folder is the package ``kejia_arm.urdf``)."""

from __future__ import annotations

from pathlib import Path

import kejia_arm.urdf as _urdf_pkg

URDF_DIR = Path(_urdf_pkg.__file__).resolve().parent
ARM_URDF = URDF_DIR / "kejia_arm.urdf"
PACKAGE_XML = URDF_DIR / "package.xml"
SCENES_DIR = URDF_DIR / "scenes"
PACKAGE_NAME = "kejia_arm"
