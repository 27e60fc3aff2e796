"""Marker positions of Pose2Sim's OpenSim model, in its pelvis frame, at given coordinate values.

Run by Pose2Sim's interpreter (it imports ``opensim`` and ``Pose2Sim``, not
kctrack) for :mod:`opensim_conventions`: reads a JSON ``{pose name:
{coordinate: radians}}`` and writes ``{pose name: {marker: [x, y, z]}}``;
every coordinate not named is 0. The markers are those of Pose2Sim's
BODY_25B and COCO_133 marker sets (the latter for the hands).

    P2S/bin/python benchmarks/opensim_pose_probe.py poses.json markers.json
"""

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import opensim
import Pose2Sim

SETUP = Path(Pose2Sim.__file__).parent / "OpenSim_Setup"


def main() -> None:
    poses = json.loads(Path(sys.argv[1]).read_text())
    model = opensim.Model(str(SETUP / "Model_Pose2Sim_simple.osim"))
    markers = {}
    for name in ("Markers_Body25b.xml", "Markers_Coco133.xml"):
        for m in ET.parse(SETUP / name).getroot().iter("Marker"):
            body = m.findtext("socket_parent_frame").split("/")[-1]
            location = [float(v) for v in m.findtext("location").split()]
            markers.setdefault(m.get("name"), (body, location))
    state = model.initSystem()
    coordinates = model.getCoordinateSet()
    names = [coordinates.get(i).getName() for i in range(coordinates.getSize())]
    bodies = model.getBodySet()
    out = {}
    for pose, values in poses.items():
        for n in names:
            coordinates.get(n).setValue(state, float(values.get(n, 0.0)), False)
        model.realizePosition(state)
        pelvis = bodies.get("pelvis")
        out[pose] = {}
        for marker, (body, location) in markers.items():
            p = bodies.get(body).findStationLocationInAnotherFrame(
                state, opensim.Vec3(*location), pelvis
            )
            out[pose][marker] = [p.get(0), p.get(1), p.get(2)]
    Path(sys.argv[2]).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
