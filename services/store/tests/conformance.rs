//! One conformance suite for both backends: every test runs on a fresh SQLite file and on
//! the test machine's real Postgres (127.0.0.1:5432, database `test`, a schema of its own).
//! Postgres must be there: with it missing the suite fails, it does not skip.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::time::Duration;

use serde_json::json;
use store::{
    Cancel, CandidateRow, FailOutcome, GenerationRow, ItemState, JobQuery, NewItem, Queue, Records,
    RetryPolicy, Store, StoreError, Tokens,
};

const POSTGRES: &str = "postgres://postgres@127.0.0.1:5432/test";

/// A fresh store of each backend: SQLite in a temporary folder, Postgres in a new schema
/// (named, to be dropped after).
async fn stores() -> Vec<(Store, Option<tempfile::TempDir>, Option<String>)> {
    let dir = tempfile::tempdir().unwrap();
    let sqlite =
        Store::connect(&format!("sqlite:{}", dir.path().join("store.db").display())).await.unwrap();
    let url = postgres_url();
    let schema = format!(
        "t_{}_{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
            % 1_000_000_000
    );
    let pg = Store::connect_with(&url, Some(&schema))
        .await
        .unwrap_or_else(|e| panic!("Postgres at {url} is required for the store's tests: {e}"));
    vec![(sqlite, Some(dir), None), (pg, None, Some(schema))]
}

/// The test machine's Postgres, or `ROBOTSMITH_TEST_POSTGRES`.
fn postgres_url() -> String {
    std::env::var("ROBOTSMITH_TEST_POSTGRES").unwrap_or_else(|_| POSTGRES.into())
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap()
}

/// Run `body` on each backend.
fn conformance<F, Fut>(body: F)
where
    F: Fn(Store) -> Fut,
    Fut: Future<Output = ()>,
{
    rt().block_on(async {
        for (store, _dir, schema) in stores().await {
            let name = store.backend_name();
            eprintln!("-- {name}");
            body(store.clone()).await;
            store.close().await;
            if let Some(schema) = schema {
                Store::drop_schema(&postgres_url(), &schema).await.unwrap();
            }
        }
    });
}

const LEASE: Duration = Duration::from_secs(30);

#[test]
fn migrations_apply_once_and_again_harmlessly() {
    conformance(|s| async move {
        s.migrate().await.unwrap();
        s.migrate().await.unwrap();
        let now = s.now_ms().await.unwrap();
        assert!(now > 1_700_000_000_000, "{} clock: {now}", s.backend_name());
    });
}

#[test]
fn jobs_are_claimed_oldest_first_once_each_and_completed_with_their_token() {
    conformance(|s| async move {
        let ids = s
            .enqueue(&[
                NewItem::new("rollout", json!({"i": 0})),
                NewItem::new("rollout", json!({"i": 1})),
                NewItem::new("other", json!({})),
            ])
            .await
            .unwrap();
        assert_eq!(ids.len(), 3);
        let a = s.claim("rollout", "w1", LEASE).await.unwrap().unwrap();
        let b = s.claim("rollout", "w2", LEASE).await.unwrap().unwrap();
        assert_eq!((a.id, b.id), (ids[0], ids[1]));
        assert_eq!((a.payload["i"].as_i64(), a.attempt), (Some(0), 1));
        assert!(s.claim("rollout", "w3", LEASE).await.unwrap().is_none(), "{}", s.backend_name());
        s.complete(&a, &json!({"score": 0.5})).await.unwrap();
        let row = s.job(a.id).await.unwrap().unwrap();
        assert_eq!((row.state, row.result), (ItemState::Done, Some(json!({"score": 0.5}))));
        // A second completion with the same (now spent) lease is refused.
        assert!(s.complete(&a, &json!({"score": 0.9})).await.is_err());
        assert_eq!(s.job(a.id).await.unwrap().unwrap().result, Some(json!({"score": 0.5})));
        let d = s.depth(Some("rollout")).await.unwrap();
        assert_eq!((d.queued, d.leased, d.done, d.dead), (0, 1, 1, 0));
        assert_eq!(s.depth(None).await.unwrap().queued, 1);
    });
}

#[test]
fn an_expired_lease_is_requeued_and_the_stale_workers_late_writes_are_refused() {
    conformance(|s| async move {
        let id = s.enqueue(&[NewItem::new("rollout", json!({}))]).await.unwrap()[0];
        let stale = s.claim("rollout", "w1", Duration::from_millis(200)).await.unwrap().unwrap();
        s.heartbeat(&stale, Duration::from_millis(200)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(450)).await;
        // Expired but not yet reaped: the lease is already dead for writes.
        assert!(s.heartbeat(&stale, LEASE).await.is_err());
        assert_eq!(s.reap().await.unwrap(), 1);
        let row = s.job(id).await.unwrap().unwrap();
        assert_eq!(row.state, ItemState::Queued);
        assert!(row.last_error.unwrap().contains("w1"));
        let fresh = s.claim("rollout", "w2", LEASE).await.unwrap().unwrap();
        assert_eq!((fresh.id, fresh.attempt), (id, 2));
        assert!(fresh.token > stale.token);
        let late = s.complete(&stale, &json!({"score": 0.1})).await.unwrap_err();
        assert!(late.to_string().contains("not the job's current one"), "{late}");
        assert!(s.fail(&stale, "late", &RetryPolicy::default()).await.is_err());
        s.complete(&fresh, &json!({"score": 0.7})).await.unwrap();
        let row = s.job(id).await.unwrap().unwrap();
        assert_eq!((row.state, row.worker.as_deref()), (ItemState::Done, Some("w2")));
        assert_eq!(row.result, Some(json!({"score": 0.7})));
    });
}

#[test]
fn failures_back_off_and_a_job_dies_when_its_attempts_are_spent() {
    conformance(|s| async move {
        let job = NewItem { max_attempts: 2, ..NewItem::new("rollout", json!({})) };
        let id = s.enqueue(&[job]).await.unwrap()[0];
        let policy = RetryPolicy { base: Duration::from_secs(2), max: Duration::from_secs(4) };
        let first = s.claim("rollout", "w1", LEASE).await.unwrap().unwrap();
        let before = s.now_ms().await.unwrap();
        let FailOutcome::Retry { at_ms } =
            s.fail(&first, "NaN in the rollout", &policy).await.unwrap()
        else {
            panic!("the first failure is retried")
        };
        let after = s.now_ms().await.unwrap();
        // Backoff with jitter: between half and all of 2 s after the failure, which came
        // between `before` and `after` (however slow the machine is).
        assert!(at_ms - before >= 999 && at_ms - after <= 2001, "{before} {at_ms} {after}");
        if s.now_ms().await.unwrap() < at_ms {
            assert!(
                s.claim("rollout", "w1", LEASE).await.unwrap().is_none(),
                "not before its time"
            );
        }
        let wait = (at_ms - s.now_ms().await.unwrap()).max(0) as u64 + 50;
        tokio::time::sleep(Duration::from_millis(wait)).await;
        let second = s.claim("rollout", "w2", LEASE).await.unwrap().unwrap();
        assert_eq!(second.attempt, 2);
        assert_eq!(s.fail(&second, "NaN again", &policy).await.unwrap(), FailOutcome::Dead);
        let row = s.job(id).await.unwrap().unwrap();
        assert_eq!((row.state, row.attempts), (ItemState::Dead, 2));
        assert_eq!(row.last_error.as_deref(), Some("NaN again"));
        // An expired lease on its last attempt goes to the dead state too.
        let id = s
            .enqueue(&[NewItem { max_attempts: 1, ..NewItem::new("rollout", json!({})) }])
            .await
            .unwrap()[0];
        s.claim("rollout", "w3", Duration::from_millis(50)).await.unwrap().unwrap();
        tokio::time::sleep(Duration::from_millis(120)).await;
        assert_eq!(s.reap().await.unwrap(), 1);
        assert_eq!(s.job(id).await.unwrap().unwrap().state, ItemState::Dead);
    });
}

#[test]
fn an_idempotency_key_makes_one_job_however_often_it_is_sent() {
    conformance(|s| async move {
        let a = s
            .enqueue(&[NewItem {
                idempotency_key: Some("k1".into()),
                ..NewItem::new("rollout", json!({"n": 1}))
            }])
            .await
            .unwrap();
        let b = s
            .enqueue(&[NewItem {
                idempotency_key: Some("k1".into()),
                ..NewItem::new("rollout", json!({"n": 2}))
            }])
            .await
            .unwrap();
        assert_eq!(a, b);
        assert_eq!(s.depth(None).await.unwrap().queued, 1);

        let spec = json!({"name": "reach"});
        let first =
            s.submit("reach", &spec, &json!({"seed": 0}), Some("submit-1"), None).await.unwrap();
        let again =
            s.submit("reach", &spec, &json!({"seed": 0}), Some("submit-1"), None).await.unwrap();
        assert!(first.created && !again.created);
        assert_eq!(
            (first.task_id, first.job_id, first.queue_id),
            (again.task_id, again.job_id, again.queue_id)
        );
        let other = s.submit("reach", &spec, &json!({"seed": 0}), None, None).await.unwrap();
        assert_ne!(other.job_id, first.job_id);
        // The job starts as a queue item of kind `job`.
        assert_eq!(s.depth(Some("job")).await.unwrap().queued, 2);
        let lease = s.claim("job", "orchestrator", LEASE).await.unwrap().unwrap();
        assert_eq!(lease.payload, json!({"job_id": first.job_id}));
        let record = s.job_record(first.job_id).await.unwrap().unwrap();
        assert_eq!(
            (record.task_name.as_str(), record.state.as_str(), record.stage.as_str()),
            ("reach", "queued", "design")
        );
    });
}

#[test]
fn concurrent_submissions_with_one_key_make_one_job() {
    conformance(|s| async move {
        let spec = json!({"name": "flatten_dough"});
        let tries = (0..8).map(|_| {
            let s = s.clone();
            let spec = spec.clone();
            tokio::spawn(async move {
                s.submit("flatten_dough", &spec, &json!({}), Some("same"), None).await.unwrap()
            })
        });
        let mut made = Vec::new();
        for t in tries {
            made.push(t.await.unwrap());
        }
        assert_eq!(made.iter().filter(|m| m.created).count(), 1, "{}", s.backend_name());
        assert!(made.iter().all(|m| m.job_id == made[0].job_id));
        assert_eq!(s.depth(Some("job")).await.unwrap().queued, 1);
    });
}

#[test]
fn concurrent_claimers_never_take_the_same_job() {
    conformance(|s| async move {
        let jobs: Vec<NewItem> =
            (0..60).map(|i| NewItem::new("rollout", json!({"i": i}))).collect();
        s.enqueue(&jobs).await.unwrap();
        let workers = (0..4).map(|w| {
            let s = s.clone();
            tokio::spawn(async move {
                let mut got = Vec::new();
                while let Some(lease) = s.claim("rollout", &format!("w{w}"), LEASE).await.unwrap() {
                    s.complete(&lease, &json!({"by": w})).await.unwrap();
                    got.push(lease.id);
                }
                got
            })
        });
        let mut all = Vec::new();
        for w in workers {
            all.extend(w.await.unwrap());
        }
        let n = all.len();
        all.sort();
        all.dedup();
        assert_eq!((n, all.len()), (60, 60), "{}: each job exactly once", s.backend_name());
        assert_eq!(s.depth(Some("rollout")).await.unwrap().done, 60);
    });
}

#[test]
fn a_generation_and_its_candidates_are_recorded_together_and_once() {
    conformance(|s| async move {
        let job = s.submit("reach", &json!({}), &json!({}), None, None).await.unwrap().job_id;
        let g0 = GenerationRow {
            index: 0,
            checkpoint: json!({"mean": [0.5, 0.5], "sigma": 0.3}),
            best: 0.9,
            mean: 0.6,
            worst: 0.1,
        };
        let candidates: Vec<CandidateRow> = (0..3)
            .map(|i| CandidateRow {
                index: i,
                parameters: json!([0.1 * i as f64, 0.5]),
                score: if i == 2 { None } else { Some(0.9 - 0.4 * i as f64) },
                status: if i == 2 { "failed".into() } else { "scored".into() },
                reason: (i == 2).then(|| "the simulation blew up".to_string()),
                worker: Some(format!("w{i}")),
                seconds: Some(1.5),
            })
            .collect();
        assert!(s.record_generation(job, &g0, &candidates).await.unwrap());
        // The same generation again (a resumed orchestrator) changes nothing.
        let again = GenerationRow { best: 0.0, ..g0.clone() };
        assert!(!s.record_generation(job, &again, &candidates[..1]).await.unwrap());
        assert_eq!(s.generations(job).await.unwrap(), vec![g0.clone()]);
        assert_eq!(s.candidates(job, 0).await.unwrap(), candidates);
        // A bad candidate writes nothing, the generation included.
        let g1 = GenerationRow { index: 1, ..g0.clone() };
        let bad = CandidateRow { status: "maybe".into(), ..candidates[0].clone() };
        let err = s.record_generation(job, &g1, &[bad]).await.unwrap_err();
        assert!(err.to_string().contains("candidates[0].status"), "{err}");
        assert_eq!(s.last_generation(job).await.unwrap(), Some(g0));

        s.set_job(job, store::JobStatus::Running, "optimise", None, None).await.unwrap();
        s.set_job(job, store::JobStatus::Done, "report", Some(&json!({"best": 0.9})), None)
            .await
            .unwrap();
        let r = s.job_record(job).await.unwrap().unwrap();
        assert_eq!((r.state.as_str(), r.result), ("done", Some(json!({"best": 0.9}))));
        assert!(s.set_job(job + 1000, store::JobStatus::Done, "x", None, None).await.is_err());

        s.put_artifact(job, "tool.stl", "model/stl", "runs/1/tool.stl", 684).await.unwrap();
        s.put_artifact(job, "tool.stl", "model/stl", "runs/1/tool-2.stl", 700).await.unwrap();
        s.put_artifact(job, "design.json", "application/json", "runs/1/design.json", 90)
            .await
            .unwrap();
        let a = s.artifacts(job).await.unwrap();
        assert_eq!(a.len(), 2);
        assert_eq!(a[1], ("tool.stl".into(), "model/stl".into(), "runs/1/tool-2.stl".into(), 700));
    });
}

#[test]
fn a_bad_url_or_schema_is_a_clear_error() {
    rt().block_on(async {
        let err = Store::connect("mysql://localhost/x").await.unwrap_err();
        assert!(err.to_string().contains("neither sqlite:PATH nor postgres://"), "{err}");
        let err = Store::connect_with(POSTGRES, Some("bad; DROP")).await.unwrap_err();
        assert!(err.to_string().contains("letters, digits and _ only"), "{err}");
    });
}

#[test]
fn a_released_job_is_queued_again_without_spending_an_attempt() {
    conformance(|s| async move {
        let id = s.enqueue(&[NewItem::new("rollout", json!({}))]).await.unwrap()[0];
        let first = s.claim("rollout", "w1", LEASE).await.unwrap().unwrap();
        s.release(&first).await.unwrap();
        let row = s.job(id).await.unwrap().unwrap();
        assert_eq!((row.state, row.attempts, row.worker), (ItemState::Queued, 0, None));
        // The released lease is spent: no second release, no late result.
        assert!(s.release(&first).await.is_err());
        let second = s.claim("rollout", "w2", LEASE).await.unwrap().unwrap();
        assert_eq!(second.attempt, 1);
        assert!(s.complete(&first, &json!({})).await.is_err());
        s.complete(&second, &json!({"ok": true})).await.unwrap();
    });
}

#[test]
fn a_job_keeps_its_task_and_its_first_design() {
    conformance(|s| async move {
        let spec = json!({"name": "reach", "goal": "g"});
        let a = s.submit("reach", &spec, &json!({"seed": 1}), None, None).await.unwrap();
        let b = s.submit("lift", &json!({"name": "lift"}), &json!({}), None, None).await.unwrap();
        assert_eq!(s.job_task(a.job_id).await.unwrap(), Some(spec));
        assert_eq!(s.job_task(9999).await.unwrap(), None);
        assert_eq!(s.design(a.job_id).await.unwrap(), None);
        let first = s.put_design(a.job_id, &json!({"tool": 1})).await.unwrap();
        let again = s.put_design(a.job_id, &json!({"tool": 2})).await.unwrap();
        assert_eq!((first.clone(), again), (json!({"tool": 1}), json!({"tool": 1})));
        assert_eq!(s.design(a.job_id).await.unwrap(), Some(first));
        let jobs = s.jobs(JobQuery::newest(10)).await.unwrap();
        let ids: Vec<i64> = jobs.iter().map(|j| j.job_id).collect();
        assert_eq!(ids, vec![b.job_id, a.job_id], "newest first");
        assert_eq!(jobs[1].options, json!({"seed": 1}));
        assert_eq!(s.jobs(JobQuery::newest(1)).await.unwrap().len(), 1);
    });
}

#[test]
fn jobs_page_newest_first_and_by_owner() {
    conformance(|s| async move {
        let alice = s.put_token("alice", "h-alice", false, 60).await.unwrap();
        let bob = s.put_token("bob", "h-bob", false, 60).await.unwrap();
        let mut mine = Vec::new();
        for i in 0..5 {
            let owner = if i % 2 == 0 { alice.id } else { bob.id };
            let j = s.submit("reach", &json!({}), &json!({}), None, Some(owner)).await.unwrap();
            if owner == alice.id {
                mine.push(j.job_id);
            }
        }
        mine.reverse();
        let page = |owner, before, limit| {
            let s = s.clone();
            async move {
                let q = JobQuery { owner, before, limit };
                s.jobs(q).await.unwrap().into_iter().map(|j| j.job_id).collect::<Vec<_>>()
            }
        };
        assert_eq!(page(Some(alice.id), None, 10).await, mine);
        let first = page(Some(alice.id), None, 2).await;
        assert_eq!(first, mine[..2]);
        assert_eq!(page(Some(alice.id), Some(first[1]), 2).await, mine[2..]);
        assert_eq!(page(None, None, 10).await.len(), 5);
        let record = s.job_record(mine[0]).await.unwrap().unwrap();
        assert_eq!(record.owner, Some(alice.id));
        assert!(record.created_ms > 0 && record.updated_ms >= record.created_ms);
    });
}

#[test]
fn tokens_are_found_by_hash_until_revoked_and_names_are_unique() {
    conformance(|s| async move {
        let t = s.put_token("ci", "abc", true, 120).await.unwrap();
        assert!(t.admin && t.rate_per_minute == 120 && !t.revoked);
        assert_eq!(s.token_by_hash("abc").await.unwrap(), Some(t.clone()));
        assert_eq!(s.token_by_hash("abd").await.unwrap(), None);
        let e = s.put_token("ci", "other", false, 1).await.unwrap_err();
        assert!(matches!(e, StoreError::Taken(_)), "{e}");
        let e = s.put_token("", "x", false, 1).await.unwrap_err().to_string();
        assert!(e.starts_with("name:"), "{e}");
        let e = s.put_token("z", "y", false, 0).await.unwrap_err().to_string();
        assert!(e.starts_with("rate_per_minute:"), "{e}");
        assert!(s.revoke_token("ci").await.unwrap());
        assert!(!s.revoke_token("ci").await.unwrap());
        assert_eq!(s.token_by_hash("abc").await.unwrap(), None);
        assert!(s.tokens().await.unwrap()[0].revoked);
    });
}

#[test]
fn a_canceled_job_withdraws_its_queued_work_and_is_never_moved_again() {
    conformance(|s| async move {
        let a = s.submit("reach", &json!({}), &json!({}), None, None).await.unwrap();
        let b = s.submit("reach", &json!({}), &json!({}), None, None).await.unwrap();
        // a's rollouts, and another job's that must stay.
        let rollout = |key: String| NewItem {
            idempotency_key: Some(key),
            ..NewItem::new("rollout", json!({}))
        };
        let keys = [format!("job{}:g0:c0", a.job_id), format!("job{}:g0:c0", b.job_id)];
        let ids = s.enqueue(&[rollout(keys[0].clone()), rollout(keys[1].clone())]).await.unwrap();
        let version = |id| {
            let s = s.clone();
            async move { s.job_version(id).await.unwrap().unwrap().0 }
        };
        let v0 = version(a.job_id).await;
        assert_eq!(s.cancel_job(a.job_id).await.unwrap(), Some(Cancel::Canceled));
        assert!(version(a.job_id).await > v0, "a cancel is a new version");
        assert_eq!(
            s.cancel_job(a.job_id).await.unwrap(),
            Some(Cancel::Ended(store::JobStatus::Canceled))
        );
        assert_eq!(s.job_version(9999).await.unwrap(), None);
        let v1 = version(b.job_id).await;
        let g = GenerationRow { index: 0, checkpoint: json!({}), best: 1.0, mean: 1.0, worst: 1.0 };
        assert!(s.record_generation(b.job_id, &g, &[]).await.unwrap());
        let v2 = version(b.job_id).await;
        assert!(v2 > v1, "a generation is a new version");
        assert_eq!(s.cancel_job(9999).await.unwrap(), None);
        // a's start and rollout are withdrawn; b's are still there to claim.
        let claimed = s.claim("job", "o", LEASE).await.unwrap().unwrap();
        assert_eq!(claimed.payload, json!({"job_id": b.job_id}));
        assert!(s.claim("job", "o", LEASE).await.unwrap().is_none());
        let r = s.claim("rollout", "w", LEASE).await.unwrap().unwrap();
        assert!(s.claim("rollout", "w", LEASE).await.unwrap().is_none());
        assert_eq!(r.id, ids[1], "the other job's rollout");
        assert_eq!(s.job(ids[0]).await.unwrap().unwrap().state, ItemState::Dead);
        let e =
            s.set_job(a.job_id, store::JobStatus::Running, "design", None, None).await.unwrap_err();
        assert!(matches!(e, StoreError::Canceled(id) if id == a.job_id), "{e}");
        let record = s.job_record(a.job_id).await.unwrap().unwrap();
        assert_eq!(
            (record.state.as_str(), record.error.as_deref()),
            ("canceled", Some("canceled on request"))
        );
        s.set_job(b.job_id, store::JobStatus::Done, "finished", Some(&json!({})), None)
            .await
            .unwrap();
        assert!(version(b.job_id).await > v2, "a state is a new version");
        assert_eq!(
            s.cancel_job(b.job_id).await.unwrap(),
            Some(Cancel::Ended(store::JobStatus::Done))
        );
    });
}
