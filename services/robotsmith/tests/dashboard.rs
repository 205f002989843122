//! The dashboard in the system's headless Chromium (driven over WebDriver by chromedriver)
//! against `robotsmith serve` with every role and the embedded SQLite store: sign in with a
//! token made by `robotsmith token create`, see the form refuse bad task JSON (the
//! browser's parse error, then the server's field path), submit a quick task, and follow
//! its job page until it shows the generation, the plot and the tool's five renders. The
//! page is saved as `dashboard.png` in the test's target folder, to be looked at.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod support;

use std::time::Duration;

use serde_json::json;
use support::webdriver::Driver;
use support::webdriver::Session;
use support::{robotsmith, serve};

/// A token made by `robotsmith token create` in `dir` (an admin's with `extra` `--admin`).
fn token(dir: &std::path::Path, extra: &[&str]) -> String {
    let made = robotsmith()
        .current_dir(dir)
        .args(["token", "create", "--name", "browser"])
        .args(extra)
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let secret = String::from_utf8(made.stdout).unwrap().trim().to_string();
    assert!(secret.starts_with("rs_"), "{secret}");
    secret
}

/// Open the dashboard at `base`, which asks for a token without one, and sign in with
/// `secret`: the form then lists the nine built-in tasks.
fn sign_in(browser: &Session, base: &str, secret: &str) {
    browser.goto(&format!("{base}/"));
    browser.wait_for(
        "the token box",
        "const e = document.querySelector('#token-input'); return !!e && e.offsetParent !== null;",
        Duration::from_secs(20),
    );
    browser.type_into("#token-input", secret);
    browser.click("#token-save");
    browser.wait_for(
        "the built-in tasks in the form",
        "return document.querySelectorAll('#builtin-select option').length === 9;",
        Duration::from_secs(20),
    );
}

#[test]
fn a_task_submitted_from_the_form_shows_its_generations_and_renders() {
    let dir = tempfile::tempdir().unwrap();
    let secret = token(dir.path(), &[]);
    let served = serve(dir.path(), "all", &["--workers", "2"]);
    let base = served.http.clone().expect("the api role prints its address");
    let driver = Driver::start();
    let browser = driver.session(1280, 1400);
    sign_in(&browser, &base, &secret);

    // Bad task JSON: caught in the browser, never sent.
    browser.click("#task-kind-json");
    browser.script(
        "const t = document.querySelector('#task-json'); t.value = arguments[0]; \
         t.dispatchEvent(new Event('input', {bubbles: true}));",
        json!(["{\"name\": \"reach\","]),
    );
    browser.click("#submit-button");
    browser.wait_for(
        "the browser's JSON error on the form",
        "const e = document.querySelector('#form-error'); \
         return !!e && e.offsetParent !== null && /JSON/i.test(e.textContent);",
        Duration::from_secs(10),
    );
    // A task document that parses but breaks a rule: the server's field path.
    let mut doc = serde_json::to_value(tasks::TaskSpec::builtin("reach").unwrap()).unwrap();
    doc["tool"]["mass"] = json!(-1.0);
    browser.script(
        "const t = document.querySelector('#task-json'); t.value = arguments[0]; \
         t.dispatchEvent(new Event('input', {bubbles: true}));",
        json!([doc.to_string()]),
    );
    browser.click("#submit-button");
    browser.wait_for(
        "the server's field path on the form",
        "const e = document.querySelector('#form-error'); \
         return !!e && e.textContent.includes('task.tool.mass');",
        Duration::from_secs(10),
    );

    // A quick built-in task.
    browser.click("#task-kind-builtin");
    browser.script(
        "const s = document.querySelector('#builtin-select'); s.value = 'reach'; \
         s.dispatchEvent(new Event('change', {bubbles: true}));",
        json!([]),
    );
    for (field, value) in [("#opt-generations", "1"), ("#opt-population", "2"), ("#opt-seed", "3")]
    {
        browser.type_into(field, value);
    }
    browser.click("#submit-button");
    browser.wait_for(
        "the job page",
        "return /^#\\/jobs\\/\\d+$/.test(location.hash) && !!document.querySelector('#job-page');",
        Duration::from_secs(20),
    );
    browser.wait_for(
        "a recorded generation, the job done and its five renders loaded",
        "const state = document.querySelector('#job-state'); \
         const rows = document.querySelectorAll('#generations-table tr.generation').length; \
         const imgs = [...document.querySelectorAll('#renders img.render')]; \
         const loaded = imgs.filter(i => i.complete && i.naturalWidth > 0).length; \
         if (state && /failed|canceled/.test(state.textContent)) return 'job ' + state.textContent; \
         return (rows >= 1 && loaded === 5 && /done/.test(state.textContent)) || \
           ('rows ' + rows + ', renders ' + loaded + ', state ' + (state && state.textContent));",
        Duration::from_secs(600),
    );
    // The plot has a line per series, and the design and downloads are there.
    let shown = browser.script(
        "return {paths: document.querySelectorAll('#plot path, #plot polyline').length, \
          design: document.querySelector('#design-json').textContent.length, \
          downloads: document.querySelectorAll('#downloads button.download').length, \
          best: document.querySelector('#job-best').textContent};",
        json!([]),
    );
    assert!(shown["paths"].as_u64().unwrap() >= 2, "{shown}");
    assert!(shown["design"].as_u64().unwrap() > 100, "{shown}");
    assert!(shown["downloads"].as_u64().unwrap() >= 5, "{shown}");
    // The best rollout plays in the page: its GIF (filmed by the render service) has
    // loaded, and it is an animation (more than one frame: a GIF's frames each start with
    // an image descriptor after a graphic control extension).
    browser.wait_for(
        "the rollout's GIF on the job page",
        "const i = document.querySelector('#rollout img.rollout-gif'); \
         return (!!i && i.complete && i.naturalWidth > 0) || document.querySelector('#rollout').textContent;",
        Duration::from_secs(120),
    );
    let frames = browser.script(
        "const id = location.hash.split('/').pop(); \
         return api(`/v1/jobs/${id}/artifacts/rollout.gif`, {blob: true}) \
           .then(r => r.data.arrayBuffer()).then(b => { \
           const v = new Uint8Array(b); let n = 0; \
           for (let k = 0; k + 2 < v.length; k++) if (v[k] === 0x21 && v[k + 1] === 0xF9 && v[k + 2] === 4) n++; \
           return n; });",
        json!([]),
    );
    assert!(frames.as_u64().unwrap() > 10, "the GIF has {frames} frames");
    // ... and it advances in the page: two screenshots of it 2.5 s apart differ (the job
    // is done, so nothing else on the page moves).
    browser
        .script("document.querySelector('#rollout img.rollout-gif').scrollIntoView();", json!([]));
    let first = browser.screenshot();
    std::thread::sleep(Duration::from_millis(2500));
    let later = browser.screenshot();
    assert_ne!(first, later, "the rollout's animation did not advance");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-rollout.png");
    std::fs::write(&out, &later).unwrap();
    println!("screenshot: {}", out.display());
    // The tool in 3D: drawn from tool.glb in more than a few colours (a blank or one-colour
    // canvas is a failure), and a drag turns it: the picture changes.
    browser.wait_for(
        "the tool drawn in the 3D view",
        "const c = document.querySelector('#tool-3d'); \
         const note = document.querySelector('#tool-3d-note').textContent; \
         return (!!c && !c.hidden && Number(c.dataset.colours) >= 8) || note;",
        Duration::from_secs(60),
    );
    let turned = browser.script(
        "const c = document.querySelector('#tool-3d'); const before = c.toDataURL(); \
         c.dispatchEvent(new PointerEvent('pointerdown', {clientX: 100, clientY: 100, pointerId: 1})); \
         c.dispatchEvent(new PointerEvent('pointermove', {clientX: 220, clientY: 130, pointerId: 1})); \
         c.dispatchEvent(new PointerEvent('pointerup', {pointerId: 1})); \
         return {changed: c.toDataURL() !== before, colours: Number(c.dataset.colours)};",
        json!([]),
    );
    assert_eq!(turned["changed"], true, "{turned}");
    assert!(turned["colours"].as_u64().unwrap() >= 8, "{turned}");
    browser.script("document.querySelector('#tool-3d').scrollIntoView();", json!([]));
    let view = browser.screenshot();
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-3d.png");
    std::fs::write(&out, &view).unwrap();
    println!("screenshot: {}", out.display());
    browser.script("window.scrollTo(0, 0);", json!([]));
    let png = browser.screenshot();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png");
    std::fs::write(&out, &png).unwrap();
    println!("screenshot: {}", out.display());
    browser.quit();
    assert!(served.terminate(Duration::from_secs(30)).success());
}

#[test]
fn no_auth_is_only_for_a_loopback_address_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let refused = robotsmith()
        .current_dir(dir.path())
        .args(["serve", "--no-auth", "--http", "0.0.0.0:0"])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(why.contains("--no-auth is only for the api role on a loopback address"), "{why}");
    assert!(!dir.path().join("robotsmith.db").exists(), "nothing was made");
    let served = serve(dir.path(), "open", &["--services", "api", "--no-auth"]);
    let base = served.http.clone().unwrap();
    let me: serde_json::Value =
        reqwest::blocking::get(format!("{base}/v1/me")).unwrap().json().unwrap();
    assert_eq!(me["auth"], "open");
    assert!(served.logs().contains("warning: --no-auth"), "{}", served.logs());
    assert!(served.terminate(Duration::from_secs(30)).success());
}

/// A job the model designer made (kept in the store as the orchestrator keeps one: its
/// summary, critic.json and each round's five renders under rounds/N/) shows the critic's
/// rounds on its page: the verdict, the changes asked for, the rationale and the renders.
#[test]
fn a_model_designed_job_shows_the_critics_rounds_with_their_renders() {
    use store::{ArtifactStore, JobStatus, Records};
    let dir = tempfile::tempdir().unwrap();
    // An admin's token: the job below was made with no owner.
    let secret = token(dir.path(), &["--admin"]);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let url = format!("sqlite:{}", dir.path().join("robotsmith.db").display());
    let job = rt.block_on(async {
        let store = store::Store::connect(&url).await.unwrap();
        let task = serde_json::to_value(tasks::TaskSpec::builtin("reach").unwrap()).unwrap();
        let options = serde_json::to_value(pipeline::JobOptions::default()).unwrap();
        let job = store.submit("reach", &task, &options, None, None).await.unwrap().job_id;
        let summary = json!({"designer": "model", "note": "a rake", "rationale": "a rake"});
        store.set_job(job, JobStatus::Done, "finished", Some(&summary), None).await.unwrap();
        let artifacts = store::LocalArtifacts::new(dir.path().join("artifacts"));
        let keep = async |name: &str, media: &str, bytes: &[u8]| {
            let at = artifacts.put(job, name, bytes).unwrap();
            store.put_artifact(job, name, media, &at, bytes.len() as u64).await.unwrap();
        };
        let rounds = json!([
            {"design": {}, "rationale": "a rake with a short shaft", "repairs": 0,
             "verdict": {"verdict": "revise", "changes": ["make the shaft 10 cm longer"]}},
            {"design": {}, "rationale": "a rake with a long shaft", "repairs": 0,
             "verdict": {"verdict": "done"}},
        ]);
        keep("critic.json", "application/json", rounds.to_string().as_bytes()).await;
        for round in 1..=2 {
            let shade = render::Colour([40 * round as u8, 120, 200]);
            let png = render::Image::filled(64, 64, shade).to_png().unwrap();
            for view in ["front", "side", "top", "iso", "iso_back"] {
                keep(&format!("rounds/{round}/{view}.png"), "image/png", &png).await;
            }
        }
        job
    });

    let served = serve(dir.path(), "api", &["--services", "api"]);
    let base = served.http.clone().unwrap();
    let driver = Driver::start();
    let browser = driver.session(1280, 1400);
    sign_in(&browser, &base, &secret);
    browser.script("location.hash = arguments[0];", json!([format!("#/jobs/{job}")]));
    browser.wait_for(
        "two critic rounds with their five renders each",
        "const imgs = [...document.querySelectorAll('#critic-rounds img.round-render')]; \
         const loaded = imgs.filter(i => i.complete && i.naturalWidth > 0).length; \
         const c = document.querySelector('#critic'); \
         return loaded === 10 || ('renders ' + loaded + ': ' + (c ? c.textContent : document.body.innerText));",
        Duration::from_secs(30),
    );
    let shown = browser.script(
        "return {rounds: document.querySelectorAll('#critic-rounds .round').length, \
          changes: [...document.querySelectorAll('#critic-rounds .changes li')].map(l => l.textContent), \
          text: document.querySelector('#critic').textContent, \
          notes: document.querySelectorAll('#designer-notes p.prose').length};",
        json!([]),
    );
    assert_eq!(shown["rounds"], 2, "{shown}");
    assert_eq!(shown["changes"], json!(["make the shaft 10 cm longer"]), "{shown}");
    let text = shown["text"].as_str().unwrap();
    assert!(text.contains("revise") && text.contains("done"), "{text}");
    assert!(text.contains("a rake with a long shaft"), "{text}");
    assert_eq!(shown["notes"], 1, "the note and the same rationale are one text: {shown}");
    browser.script("document.querySelector('#critic').scrollIntoView();", json!([]));
    let png = browser.screenshot();
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-critic.png");
    std::fs::write(&out, &png).unwrap();
    println!("screenshot: {}", out.display());
    browser.quit();
    assert!(served.terminate(Duration::from_secs(30)).success());
}
