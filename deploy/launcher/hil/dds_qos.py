"""The run's own DDS profiles: [scenario] dds_best_effort (docs/scenario-format.md)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from .scenario import ScenarioError


def best_effort_profiles(source: Path, topics: list[str], target: Path) -> Path:
    """deploy/dds/profiles.xml with the writer and reader profiles of `topics` made BEST_EFFORT and VOLATILE
    ([scenario] dds_best_effort: a real-time loop, where a late sample is only late and the acknowledgements of
    reliable delivery cost the user-mode guest's one CPU), written to `target`; every process of the run uses it.
    ScenarioError when a topic has no profile there."""
    ns = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
    ET.register_namespace("", ns)
    tree = ET.parse(source)
    found = {t: 0 for t in topics}
    for kind in ("data_writer", "data_reader"):
        for el in tree.getroot().iter(f"{{{ns}}}{kind}"):
            topic = el.get("profile_name")
            if topic not in found:
                continue
            found[topic] += 1
            qos = el.find(f"{{{ns}}}qos")
            for tag, value in (("reliability", "BEST_EFFORT"), ("durability", "VOLATILE")):
                node = qos.find(f"{{{ns}}}{tag}/{{{ns}}}kind")
                if node is None:
                    raise ScenarioError(f"{source}: profile {kind} '{topic}' has no <{tag}><kind>")
                node.text = value
    missing = [t for t, n in found.items() if n < 2]
    if missing:
        raise ScenarioError(f"[scenario] dds_best_effort: no data_writer and data_reader profile for "
                            f"{', '.join(missing)} in {source}")
    tree.write(target, xml_declaration=True, encoding="UTF-8")
    return target

