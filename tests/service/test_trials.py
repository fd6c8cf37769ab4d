"""Trials API: uploads (multipart and native JSON) to 201 or to 422/413 naming the problem; the
original kept byte-exact with its sha256; listing, reading and deleting in the caller's organisation."""

from __future__ import annotations

import hashlib
import json
import uuid

import pytest
from sqlalchemy import text

from conftest import make_embedded, upload_p01  # at import: 'conftest' is this folder's only while collecting it
from datafiles import DATA

pytestmark = pytest.mark.timeout(120)


def test_upload_mat_multipart(stack, clinician, p01_bytes):
    trial = upload_p01(clinician, p01_bytes)
    assert trial["subject"] == {"code": "P01", "height_m": 1.73, "mass_kg": 73.0}
    assert trial["movement"] == "walking"
    assert trial["sha256"] == hashlib.sha256(p01_bytes).hexdigest()
    assert trial["size_bytes"] == len(p01_bytes)
    assert trial["summary"]["n_samples"] == 100 and len(trial["summary"]["sensors"]) == 7
    with stack.session() as s:
        stored = s.execute(text("SELECT upload, target_json FROM trials WHERE id = :i"),
                           {"i": uuid.UUID(trial["id"]) if stack.name == "production" else uuid.UUID(trial["id"]).hex}
                           ).one()
    assert bytes(stored.upload) == p01_bytes
    assert json.loads(stored.target_json)["subject"]["code"] == "P01"
    assert clinician.get(f"/api/v1/trials/{trial['id']}").json() == trial


def test_form_fields_override_the_file(clinician, p01_bytes):
    r = clinician.post("/api/v1/trials", files={"file": ("P01.mat", p01_bytes)},
                       data={"subject_code": "S-042", "height_m": "1.80", "mass_kg": "80", "movement": "walking"})
    assert r.status_code == 201, r.text
    assert r.json()["subject"] == {"code": "S-042", "height_m": 1.8, "mass_kg": 80.0}


def test_native_json_upload(clinician, p01_bytes):
    from solver.trials import read_trial, write_native

    target, _ = read_trial(p01_bytes, filename="P01.mat")
    native = json.dumps(write_native(target)).encode()
    r = clinician.post("/api/v1/trials", content=native, headers={"Content-Type": "application/json"})
    assert r.status_code == 201, r.text
    assert r.json()["subject"]["code"] == "P01" and r.json()["sha256"] == hashlib.sha256(native).hexdigest()


@pytest.mark.parametrize("files,data,field", [
    ({"file": ("bad.csv", b"garbage,1\n2,3\n")}, {}, "garbage"),
    ({"file": ("P01.mat", b"MATLAB 5.0 MAT-file truncated")}, {}, None),
    (None, {"movement": "walking"}, "file"),
    ({"file": ("e.json", b"")}, {}, "file"),
])
def test_malformed_uploads_are_422_with_the_field(clinician, files, data, field):
    r = clinician.post("/api/v1/trials", files=files, data=data) if files else clinician.post(
        "/api/v1/trials", data=data, files={"other": ("x", b"x")})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["detail"] and body["errors"], body
    for e in body["errors"]:
        assert set(e) >= {"field", "row", "message", "hint"} and e["message"]
    if field:
        assert any(e["field"] == field for e in body["errors"]), body


def test_bad_form_number_names_the_field(clinician, p01_bytes):
    r = clinician.post("/api/v1/trials", files={"file": ("P01.mat", p01_bytes)}, data={"height_m": "tall"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "height_m"
    r = clinician.post("/api/v1/trials", files={"file": ("P01.mat", p01_bytes)}, data={"movement": "hopping"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "movement"
    r = clinician.post("/api/v1/trials", files={"file": ("P01.mat", p01_bytes)}, data={"height_m": "7"})
    assert r.status_code == 422 and any("height" in (e["field"] or "") for e in r.json()["errors"]), r.text


def test_a_raw_recording_needs_its_sampling_rate_field(clinician):
    # gaitmap's raw foot recording has no time column: the rate comes from the form, by name
    raw = (DATA / "gaitmap_imu_sample.csv").read_bytes()
    subject = {"height_m": "1.75", "mass_kg": "70", "movement": "walking"}
    r = clinician.post("/api/v1/trials", files={"file": ("gaitmap.csv", raw)}, data=subject)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "sampling_rate_hz", r.text
    assert "sampling_rate_hz field" in r.json()["errors"][0]["hint"]
    for bad in ("fast", "2"):  # not a number; not a plausible IMU rate
        r = clinician.post("/api/v1/trials", files={"file": ("gaitmap.csv", raw)},
                           data={**subject, "sampling_rate_hz": bad})
        assert r.status_code == 422 and r.json()["errors"][0]["field"] == "sampling_rate_hz", r.text
    r = clinician.post("/api/v1/trials", files={"file": ("gaitmap.csv", raw)},
                       data={**subject, "sampling_rate_hz": "204.8"})
    assert r.status_code == 201, r.text
    summary = r.json()["summary"]
    assert summary["sampling_rate_hz"] == pytest.approx(204.8) and summary["n_strides"] == 27


def test_wrong_content_type_is_415(clinician):
    r = clinician.post("/api/v1/trials", content=b"x", headers={"Content-Type": "text/plain"})
    assert r.status_code == 415


def test_oversized_upload_is_413(tmp_path):
    stack = make_embedded(tmp_path, IMUGAIT_MAX_UPLOAD_BYTES="100000")
    try:
        stack.start_api()
        _, token = stack.account("big")
        with stack.client(token) as c:
            r = c.post("/api/v1/trials", files={"file": ("big.json", b"{" + b" " * 200_000 + b"}")})
            assert r.status_code == 413 and "limit" in r.json()["detail"]

            def chunks():  # no Content-Length: the limit holds while streaming too
                for _ in range(40):
                    yield b" " * 10_000

            r = c.post("/api/v1/trials", content=chunks(), headers={"Content-Type": "application/json"})
            assert r.status_code == 413
            r = c.post("/api/v1/trials", files={"file": ("small.json", b"{" + b" " * 99_000 + b"}")})
            assert r.status_code == 422  # within the limit: read, and refused for its content
            assert c.get("/api/v1/trials").json()["total"] == 0
    finally:
        stack.stop()


def test_list_filter_and_paginate(stack, p01_bytes):
    _, token = stack.account("list" + uuid.uuid4().hex[:4])
    with stack.client(token) as c:
        for code in ("A1", "A2", "A2"):
            r = c.post("/api/v1/trials", files={"file": ("P01.mat", p01_bytes)}, data={"subject_code": code})
            assert r.status_code == 201
        assert c.get("/api/v1/trials").json()["total"] == 3
        assert c.get("/api/v1/trials", params={"subject": "A2"}).json()["total"] == 2
        assert c.get("/api/v1/trials", params={"movement": "running"}).json()["total"] == 0
        page = c.get("/api/v1/trials", params={"limit": 2, "offset": 2}).json()
        assert len(page["items"]) == 1 and page["total"] == 3
        assert c.get("/api/v1/trials", params={"limit": 0}).status_code == 422
        assert c.get("/api/v1/trials/not-a-uuid").status_code == 422
        assert c.get(f"/api/v1/trials/{uuid.uuid4()}").status_code == 404


def test_delete_trial_with_its_jobs(stack, clinician, p01_bytes):
    trial = upload_p01(clinician, p01_bytes)
    job = clinician.post(f"/api/v1/trials/{trial['id']}/solves", json={"nodes": 20}).json()
    assert clinician.delete(f"/api/v1/trials/{trial['id']}").status_code == 409  # a solve is queued
    assert clinician.post(f"/api/v1/jobs/{job['id']}/cancel").status_code == 200
    assert clinician.delete(f"/api/v1/trials/{trial['id']}").status_code == 204
    assert clinician.get(f"/api/v1/trials/{trial['id']}").status_code == 404
    assert clinician.get(f"/api/v1/jobs/{job['id']}").status_code == 404
