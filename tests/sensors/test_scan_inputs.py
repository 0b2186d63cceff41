"""``Observation`` and ``Scan`` refuse fields of the wrong type with ObservationError naming the
field, what was given and what is expected, so that every generator call (even of a generator
that never reads the observation) answers a list or None with the project's error."""

import dataclasses

import numpy as np
import pytest

from mtgnav.generators import registry
from mtgnav.generators.api import make_generator
from mtgnav.sensors.scan import Observation, ObservationError, Scan, real_number

CLASSICAL = [e.name for e in registry.ENTRIES if not e.shipped and not e.needs]


def _bad_fields(obs):
    """(field, value, message) of wrongly typed Observation fields."""
    return [
        ("ranges", obs.ranges.tolist(), r"Observation.ranges must be a NumPy array .* got a list"),
        ("ranges", None, r"Observation.ranges must be a NumPy array .* got None \(NoneType\)"),
        ("ranges", obs.ranges.astype(str), r"Observation.ranges must be numbers .* dtype <U"),
        ("ranges", obs.ranges.astype(object), r"Observation.ranges must be numbers .* object"),
        ("ranges", obs.ranges > 0, r"Observation.ranges must be numbers .* dtype bool"),
        ("intensity", None, r"Observation.intensity must be a NumPy array"),
        ("velocities", obs.velocities.tolist(), r"Observation.velocities must be a NumPy array"),
        ("velocities", obs.velocities.astype(str), r"Observation.velocities must be numbers"),
        ("geometry", None, r"Observation.geometry must be a LidarGeometry, got None"),
    ]


def test_wrong_field_types_are_refused_on_construction(open_obs):
    for name, value, message in _bad_fields(open_obs):
        with pytest.raises(ObservationError, match=message):
            dataclasses.replace(open_obs, **{name: value})


def test_validate_catches_fields_replaced_after_construction(open_obs):
    obs = dataclasses.replace(open_obs)
    obs.ranges = None
    with pytest.raises(ObservationError, match="Observation.ranges must be a NumPy array"):
        obs.validate()


@pytest.mark.parametrize("name", CLASSICAL)
def test_every_generator_gets_the_projects_error(open_obs, name):
    gen = make_generator(name)
    with pytest.raises(ObservationError):
        gen.generate(dataclasses.replace(open_obs, ranges=open_obs.ranges.tolist()))


@pytest.mark.parametrize("name", ["geometric", "library"])
def test_generators_that_read_the_observation_name_wrong_shaped_velocities(open_obs, name):
    obs = dataclasses.replace(open_obs, velocities=np.zeros((4, 3), np.float32))
    with pytest.raises(ObservationError, match=r"velocities must have shape \(10, 2\)"):
        make_generator(name).generate(obs)


def test_integer_arrays_keep_working(open_obs):
    obs = Observation(
        open_obs.ranges.astype(np.int32),
        open_obs.intensity.astype(np.int64),
        open_obs.velocities.astype(np.int16),
        open_obs.geometry,
    )
    assert obs.validate() is obs


def test_scan_fields_are_checked(open_obs):
    geometry = open_obs.geometry
    with pytest.raises(ObservationError, match="Scan.ranges must be a NumPy array .* list"):
        Scan(open_obs.ranges[0].tolist(), open_obs.intensity[0], geometry)
    with pytest.raises(ObservationError, match="Scan.intensity must be numbers"):
        Scan(open_obs.ranges[0], open_obs.intensity[0].astype(str), geometry)
    with pytest.raises(ObservationError, match="Scan.geometry must be a LidarGeometry"):
        Scan(open_obs.ranges[0], open_obs.intensity[0], "16x1800")


def test_real_number_takes_python_and_numpy_numbers_only():
    for value in (1, 2.5, np.float32(1.5), np.int64(3), np.array(4.0), np.uint8(7)):
        assert real_number(value, "x") == float(value)
    assert np.isnan(real_number(float("nan"), "x"))  # finiteness is the caller's to check
    for value, shown in [
        ("1.0", r"'1.0' \(str\)"),
        (None, r"None \(NoneType\)"),
        (True, r"True \(bool\)"),
        (np.array([1.0, 2.0]), r"an array of shape \(2,\) and dtype float64"),
        ([1.0], r"a list of 1 item"),
        (1 + 2j, r"\(1\+2j\) \(complex\)"),
    ]:
        with pytest.raises(ObservationError, match=rf"^x must be a real number, got {shown}"):
            real_number(value, "x")
