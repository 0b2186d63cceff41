"""Routes: GeoJSON and CSV files, lon/lat <-> map frame, the carrot with forward-only progress."""

import json
import math

import numpy as np
import pytest

from mtgnav.planning.route import GeoOrigin, Route, RouteError

ORIGIN = GeoOrigin(48.137, 11.575)


def test_a_metre_east_and_north_is_the_ellipsoids_arc_at_the_origin():
    lat, lon = ORIGIN.to_latlon(np.array([[0.0, 1000.0], [1000.0, 0.0]]))
    # WGS84 meridian and parallel radii of curvature at 48.137 deg
    e2 = 6.69437999014e-3
    s2 = math.sin(math.radians(48.137)) ** 2
    m = 6378137.0 * (1 - e2) / (1 - e2 * s2) ** 1.5
    n = 6378137.0 / math.sqrt(1 - e2 * s2)
    assert (lat[0] - 48.137) == pytest.approx(math.degrees(1000.0 / m), rel=1e-4)
    assert (lon[1] - 11.575) == pytest.approx(
        math.degrees(1000.0 / (n * math.cos(math.radians(48.137)))), rel=1e-4
    )


@pytest.mark.parametrize("yaw", [0.0, 37.0, -120.0])
def test_map_frame_and_lat_lon_round_trip_over_a_few_km(yaw):
    origin = GeoOrigin(-33.9, 151.2, yaw)
    xy = np.array([[0.0, 0.0], [120.0, -45.0], [2500.0, 1800.0]])
    back = origin.to_map(*origin.to_latlon(xy))
    np.testing.assert_allclose(back, xy, atol=1e-3)


def test_the_map_yaw_turns_the_x_axis_counter_clockwise_from_east():
    origin = GeoOrigin(10.0, 20.0, 90.0)  # map x points north
    lat, lon = origin.to_latlon(np.array([100.0, 0.0]))
    assert lat > 10.0 and lon == pytest.approx(20.0, abs=1e-9)


def route_square():
    return Route(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]))


def test_the_carrot_is_where_the_route_leaves_the_reach_disc():
    r = route_square()
    c = r.carrot(np.array([1.0, 0.5]), 3.0)
    assert math.dist(c, (1.0, 0.5)) == pytest.approx(3.0) and c[1] == 0.0 and c[0] > 1.0
    c = r.carrot(np.array([9.0, 1.0]), 3.0)  # round the corner
    assert c[0] == 10.0 and math.dist(c, (9.0, 1.0)) == pytest.approx(3.0)


def test_the_way_ahead_runs_from_the_progress_point_round_corners_for_its_length():
    r = route_square()
    r.carrot(np.array([8.0, 0.5]), 3.0)  # progress at x = 8 on the first side
    ahead = r.ahead(5.0)
    np.testing.assert_allclose(ahead, [[8.0, 0.0], [10.0, 0.0], [10.0, 3.0]])
    assert r.ahead(1000.0)[-1].tolist() == r.points[-1].tolist()  # no further than its end


def test_the_carrot_is_the_end_when_the_route_ends_within_reach():
    r = route_square()
    r.carrot(np.array([9.0, 9.0]), 3.0)
    np.testing.assert_array_equal(r.carrot(np.array([2.0, 9.0]), 3.0), [0.0, 10.0])


def test_progress_only_moves_forward_and_the_robot_far_off_gets_no_carrot():
    r = route_square()
    r.carrot(np.array([10.0, 5.0]), 3.0)
    assert r.progress == pytest.approx(15.0)
    r.carrot(np.array([2.0, 0.0]), 3.0)  # back near the start: progress stays
    assert r.progress == pytest.approx(15.0)
    assert r.carrot(np.array([50.0, 50.0]), 3.0) is None
    r.reset()
    assert r.progress == 0.0


def test_a_robot_that_left_the_route_rejoins_it_further_on():
    r = Route(np.array([[0.0, 0.0], [100.0, 0.0]]), window=10.0)
    r.carrot(np.array([1.0, 0.0]), 5.0)
    c = r.carrot(np.array([60.0, 1.0]), 5.0)  # came back 60 m on, beyond the window
    assert r.progress == pytest.approx(60.0) and c[0] > 60.0


def test_a_route_that_loops_back_past_the_robot_is_not_cut_short():
    # out and back along a 2 m wide hairpin: the carrot stays on the outward leg
    r = Route(np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 2.0], [0.0, 2.0]]))
    c = r.carrot(np.array([2.0, 0.0]), 4.0)
    assert c[1] == 0.0 and c[0] == pytest.approx(6.0)


def test_geojson_and_csv_files_round_trip(tmp_path):
    r = Route(np.array([[0.0, 0.0], [35.5, -12.25], [80.0, 40.0]]))
    origin = GeoOrigin(52.5, 13.4, 15.0)
    r.to_geojson(tmp_path / "r.geojson", origin)
    r.to_csv(tmp_path / "r.csv")
    feature = json.loads((tmp_path / "r.geojson").read_text())
    assert feature["geometry"]["type"] == "LineString"
    lon, lat = feature["geometry"]["coordinates"][0]
    assert lat == pytest.approx(52.5) and lon == pytest.approx(13.4)
    np.testing.assert_allclose(Route.load(tmp_path / "r.geojson", origin).points, r.points,
                               atol=0.01)  # fmt: skip
    np.testing.assert_allclose(Route.load(tmp_path / "r.csv").points, r.points, atol=1e-3)


def test_a_multilinestring_in_a_feature_collection_is_one_route(tmp_path):
    lat, lon = ORIGIN.to_latlon(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0]]))
    ll = [[float(a), float(b), 500.0] for a, b in zip(lon, lat, strict=True)]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": ll[0][:2]}},
        {"type": "Feature", "geometry": {"type": "MultiLineString",
                                         "coordinates": [ll[:2], ll[2:]]}},
    ]}  # fmt: skip
    (tmp_path / "m.geojson").write_text(json.dumps(doc))
    r = Route.load(tmp_path / "m.geojson", ORIGIN)
    assert len(r.points) == 4 and r.length == pytest.approx(30.0, abs=0.01)


def test_csv_without_a_header_is_read(tmp_path):
    (tmp_path / "r.csv").write_text("1,2\n\n3,4\n")
    np.testing.assert_array_equal(Route.load(tmp_path / "r.csv").points, [[1, 2], [3, 4]])


LINE = {"type": "LineString", "coordinates": [[11.575, 48.137], [11.576, 48.138]]}


@pytest.mark.parametrize(
    "name, text, fault",
    [
        ("p.geojson", json.dumps({"type": "Point", "coordinates": [11.5, 48.1]}),
         "a Point, not a LineString"),
        ("one.geojson", json.dumps({"type": "LineString", "coordinates": [[11.5, 48.1]]}),
         "at least 2 points"),
        ("nan.geojson", '{"type": "LineString", "coordinates": [[11.5, NaN], [11.6, 48.1]]}',
         "not a finite number"),
        ("lat.geojson", json.dumps({"type": "LineString", "coordinates": [[48.1, 11.5],
                                                                           [48.2, 95.0]]}),
         "latitude 95 lies outside [-90, 90]"),
        ("far.geojson", json.dumps({"type": "LineString", "coordinates": [[11.5, 48.1],
                                                                           [13.4, 52.5]]}),
         "km from the origin"),
        ("bad.geojson", "{", "not JSON"),
        ("two.geojson", json.dumps({"type": "FeatureCollection", "features": [
            {"type": "Feature", "geometry": LINE}, {"type": "Feature", "geometry": LINE}]}),
         "holds 2 LineStrings"),
        ("cols.csv", "x,y\n1,2\n3,4,5\n", "row 3 has 3 columns"),
        ("word.csv", "1,2\n3,abc\n", "row 2 is not two numbers"),
        ("nan.csv", "1,2\nnan,4\n", "row 2 is not finite"),
        ("short.csv", "x,y\n1,2\n", "at least 2 points"),
        ("same.csv", "1,2\n1,2\n", "at least 2 distinct points"),
    ],
)  # fmt: skip
def test_bad_route_files_fail_in_one_line_naming_file_and_fault(tmp_path, name, text, fault):
    (tmp_path / name).write_text(text)
    with pytest.raises(RouteError) as e:
        Route.load(tmp_path / name, ORIGIN)
    msg = str(e.value)
    assert name in msg and fault in msg and "\n" not in msg


def test_a_geojson_route_needs_the_origin_and_a_missing_file_is_named(tmp_path):
    (tmp_path / "r.geojson").write_text(json.dumps(LINE))
    with pytest.raises(RouteError, match="--origin LAT,LON"):
        Route.load(tmp_path / "r.geojson")
    with pytest.raises(RouteError, match="nope.csv: no such file"):
        Route.load(tmp_path / "nope.csv")


@pytest.mark.parametrize("text", ["48.1", "48.1,x", "95,11", "48,11,0,1"])
def test_bad_origins_are_refused(text):
    with pytest.raises(RouteError, match="--origin"):
        GeoOrigin.parse(text)
