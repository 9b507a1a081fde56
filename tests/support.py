"""Constants shared by the tests and conftest.py."""

from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ADDON_MODULE = "bl_ext.user_default.dog_gait"


def lowest_crossings(motion):
    """For each hurdle, the lowest height (skin included) at which any body point crosses the
    bar's vertical plane within the bar's width, minus the bar's height."""
    out = []
    for x, y, height, heading, width in motion["hurdles"]:
        ahead_dir = np.array([np.sin(np.radians(heading)), -np.cos(np.radians(heading))])
        side_dir = np.array([-ahead_dir[1], ahead_dir[0]])
        offset = motion["points"][..., :2] - [x, y]
        ahead, side = offset @ ahead_dir, np.abs(offset @ side_dir)
        z = motion["points"][..., 2] - motion["radii"][None, :]
        cross = (np.sign(ahead[:-1]) != np.sign(ahead[1:])) & (np.minimum(side[:-1], side[1:]) < width / 2)
        t = ahead[:-1][cross] / (ahead[:-1][cross] - ahead[1:][cross])
        out.append(float((z[:-1][cross] + t * (z[1:][cross] - z[:-1][cross])).min() - height))
    return out


class RecordingLayout:
    """Stands in for a UILayout: records every property, operator and label drawn."""

    def __init__(self, log):
        self.log = log

    def prop(self, data, name, **_):
        self.log.append(("prop", name))

    def operator(self, idname, **_):
        self.log.append(("operator", idname))
        return type("Properties", (), {})()

    def label(self, text="", **_):
        self.log.append(("label", text))

    def prop_search(self, data, name, search_data, search_name, **_):
        self.log.append(("prop_search", name, search_name))

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **_):
        self.log.append(("template_list", list_type, name))

    def row(self, **_):
        return self

    column = box = row
