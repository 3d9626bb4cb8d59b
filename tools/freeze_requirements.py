"""Write the pinned requirements of the current venv, skipping what pip cannot install by name.

The ROS 2 wheels carry their Python packages' own ``*.egg-info`` folders, which ``pip freeze``
reports as distributions (``action_msgs==2.0.3``) although no index serves them: only the
``*.dist-info`` distributions are real installs. The editable salt_ros itself is left out, and
torch's local version label is dropped so that pip takes the CPU wheel on this machine's disk.
"""

import argparse
import importlib.metadata as md
import sys

HEADER = (
    "# Pinned, complete set of the project's Python dependencies (a working venv, frozen).\n"
    "# Top-level choices and why: requirements.in. Regenerate with: make lock\n"
)


def main() -> None:
    """Print requirement lines for every installable distribution, sorted by name."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    pins = {}
    for dist in md.distributions():
        if not str(getattr(dist, "_path", "")).endswith(".dist-info"):
            continue
        name = dist.metadata["Name"]
        if name.lower().replace("_", "-") == "salt-ros":
            continue
        pins[name.lower()] = f"{name}=={dist.version.split('+')[0]}"
    sys.stdout.write(HEADER + "".join(pins[k] + "\n" for k in sorted(pins)))


if __name__ == "__main__":
    main()
