//! The Meshy client against a local server that speaks Meshy's text-to-3D API over real
//! HTTP: a task made, polled and downloaded (GLB and OBJ, both arriving Z-up and aligned),
//! the id stored before polling so that a call cut short by its deadline resumes the same
//! task, FAILED and CANCELED tasks as clear errors that do not get resumed, the 429 codes,
//! and a refused key.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::time::Duration;

use agents::meshy::{Meshy, MeshyConfig, MeshyError};
use serde_json::json;
use testkit::{CreateError, MeshyServer, Outcome, box_obj};

fn config(server: &MeshyServer) -> MeshyConfig {
    MeshyConfig {
        base_url: server.base_url(),
        poll: Duration::from_millis(20),
        max_poll: Duration::from_millis(40),
        deadline: Duration::from_secs(10),
        timeout: Duration::from_secs(5),
        retries: 3,
        backoff: Duration::from_millis(20),
        ..MeshyConfig::new("msy-test")
    }
}

fn glb() -> Vec<u8> {
    include_bytes!("../../geometry/tests/data/box-y-up.glb").to_vec()
}

#[test]
fn a_task_is_made_polled_and_its_glb_comes_back_z_up_and_aligned() {
    let server = MeshyServer::start(vec![], 3, Outcome::Succeed { glb: Some(glb()), obj: None });
    let dir = tempfile::tempdir().unwrap();
    let meshy = Meshy::new(config(&server), dir.path()).unwrap();
    let mesh = meshy.generate("a scoop with a deep bowl").unwrap();
    let e = mesh.aabb().extents();
    // The file's box is 0.1 x 0.3 (up) x 0.2; aligned, the longest lies along X.
    assert!(
        (e.x - 0.3).abs() < 1e-6 && (e.y - 0.2).abs() < 1e-6 && (e.z - 0.1).abs() < 1e-6,
        "{e}"
    );
    assert!(mesh.aabb().center().length() < 1e-6, "centred: {:?}", mesh.aabb().center());
    let created = server.created();
    assert_eq!(created.len(), 1);
    assert_eq!(created[0]["mode"], "preview");
    assert_eq!(created[0]["prompt"], "a scoop with a deep bowl");
    assert_eq!(server.polls("task-1"), 4);
    assert!(server.authorization().iter().all(|a| a.as_deref() == Some("Bearer msy-test")));
    assert_eq!(meshy.tasks(), vec![("a scoop with a deep bowl".to_string(), "task-1".to_string())]);

    // Asked again, the mesh is read from the folder: no new task, no new poll.
    let again = Meshy::new(config(&server), dir.path())
        .unwrap()
        .generate("a scoop with a deep bowl")
        .unwrap();
    assert_eq!(again.aabb().extents(), mesh.aabb().extents());
    assert_eq!(server.created().len(), 1);
    assert_eq!(server.polls("task-1"), 4);
}

#[test]
fn an_obj_is_turned_from_y_up_and_aligned_like_the_glb() {
    let server = MeshyServer::start(
        vec![],
        0,
        Outcome::Succeed { glb: None, obj: Some(box_obj([0.2, 0.6, 0.4])) },
    );
    let dir = tempfile::tempdir().unwrap();
    let mesh = Meshy::new(config(&server), dir.path()).unwrap().generate("a hook").unwrap();
    let e = mesh.aabb().extents();
    assert!(
        (e.x - 0.6).abs() < 1e-6 && (e.y - 0.4).abs() < 1e-6 && (e.z - 0.2).abs() < 1e-6,
        "{e}"
    );
    assert!((mesh.volume() - 0.2 * 0.6 * 0.4).abs() < 1e-6);
    assert!(geometry::topology(&mesh).watertight);
}

#[test]
fn a_call_cut_short_by_its_deadline_resumes_the_same_task_next_time() {
    let server =
        MeshyServer::start(vec![], usize::MAX, Outcome::Succeed { glb: Some(glb()), obj: None });
    let dir = tempfile::tempdir().unwrap();
    let short = MeshyConfig { deadline: Duration::from_millis(150), ..config(&server) };
    let err = Meshy::new(short, dir.path()).unwrap().generate("a funnel").unwrap_err();
    match &err {
        MeshyError::Deadline { id, status, stored, .. } => {
            assert_eq!((id.as_str(), status.as_str()), ("task-1", "IN_PROGRESS"));
            assert!(std::path::Path::new(stored).is_file(), "{stored}");
        }
        other => panic!("expected the deadline, got {other}"),
    }
    assert!(err.to_string().contains("the next attempt resumes it"), "{err}");
    let polled = server.polls("task-1");
    assert!(polled >= 2, "{polled}");

    // A new client (a retried job) finds the stored id and polls the same task.
    server.finish_after(1);
    let mesh = Meshy::new(config(&server), dir.path()).unwrap().generate("a funnel").unwrap();
    assert_eq!(mesh.face_count(), 12);
    assert_eq!(server.created().len(), 1, "no second task was paid for");
    assert_eq!(server.polls("task-1"), 2);
}

#[test]
fn a_failed_or_canceled_task_is_an_error_with_meshys_words_and_is_not_resumed() {
    let server = MeshyServer::start(
        vec![],
        1,
        Outcome::Fail("The prompt could not be turned into a model".into()),
    );
    let dir = tempfile::tempdir().unwrap();
    let meshy = Meshy::new(config(&server), dir.path()).unwrap();
    let err = meshy.generate("a gizmo").unwrap_err();
    assert_eq!(
        err.to_string(),
        "Meshy task task-1 ended FAILED: The prompt could not be turned into a model"
    );
    // The dead task's id is gone: the next attempt makes a new task.
    let _ = meshy.generate("a gizmo").unwrap_err();
    assert_eq!(server.created().len(), 2);

    let server = MeshyServer::start(vec![], 0, Outcome::Cancel);
    let dir = tempfile::tempdir().unwrap();
    let err = Meshy::new(config(&server), dir.path()).unwrap().generate("a gizmo").unwrap_err();
    assert!(matches!(&err, MeshyError::TaskEnded { status, .. } if status == "CANCELED"), "{err}");
}

#[test]
fn the_429_codes_are_waited_out_and_a_refused_key_or_no_credit_is_not_retried() {
    let limited = |code: &str, retry_after| CreateError {
        status: 429,
        body: json!({ "type": "rate_limited", "code": code, "message": "Too many requests" }),
        retry_after,
    };
    let server = MeshyServer::start(
        vec![limited("rate_limit_exceeded", Some(1)), limited("pending_task_limit_reached", None)],
        0,
        Outcome::Succeed { glb: Some(glb()), obj: None },
    );
    let dir = tempfile::tempdir().unwrap();
    let started = std::time::Instant::now();
    Meshy::new(config(&server), dir.path()).unwrap().generate("a spatula").unwrap();
    // Retry-After: 1 was honoured (the backoff alone is 20-40 ms here).
    assert!(started.elapsed() >= Duration::from_millis(950), "{:?}", started.elapsed());
    assert_eq!(server.created().len(), 1);
    assert_eq!(server.authorization().len(), 4, "two refusals, the create, one poll");

    let always = (0..5).map(|_| limited("pending_task_limit_reached", None)).collect();
    let server = MeshyServer::start(always, 0, Outcome::Cancel);
    let dir = tempfile::tempdir().unwrap();
    let err = Meshy::new(config(&server), dir.path()).unwrap().generate("a spatula").unwrap_err();
    assert_eq!(
        err.to_string(),
        "gave up after 4 attempts: HTTP 429: Too many requests (pending_task_limit_reached)"
    );

    for (status, expected) in
        [(401, "Meshy refused the API key (HTTP 401)"), (402, "Meshy needs more credits")]
    {
        let refusal = CreateError { status, body: json!({ "message": "no" }), retry_after: None };
        let server = MeshyServer::start(vec![refusal], 0, Outcome::Cancel);
        let dir = tempfile::tempdir().unwrap();
        let err =
            Meshy::new(config(&server), dir.path()).unwrap().generate("a spatula").unwrap_err();
        assert!(err.to_string().starts_with(expected), "{err}");
        assert_eq!(server.authorization().len(), 1);
    }
}
