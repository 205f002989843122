//! The model-backed agents against a local server that speaks the OpenAI-compatible chat
//! protocol over real HTTP on 127.0.0.1: a whole proposer -> critic -> tool-user exchange
//! with real renders, and each way a server or a model can fail (invalid JSON, a design
//! that breaks the rules, a reply cut off, 429 with Retry-After, 500, a timeout, a refused
//! field, a bad key, the budget), each ending repaired, retried, or as a clear error.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::time::Duration;

use agents::chat::{ChatConfig, ChatError, Message};
use agents::model::{PlacedTool, Verdict};
use agents::{AgentError, Budget, ModelAgents, NamedPng, Transcript, Views};
use base64::Engine;
use serde_json::{Value, json};
use tasks::TaskSpec;
use testkit::{Canned, Server, completion};
use tool::{BuildOptions, BuiltTool, NoMeshSource, ToolDesign};

/// A coarse build, so that each proposal builds in well under a second.
fn build_options() -> BuildOptions {
    BuildOptions { resolution: 48, target_faces: 800, ..BuildOptions::default() }
}

fn agents(server: &Server, tweak: impl Fn(&mut ChatConfig), budget: Budget) -> ModelAgents {
    let transcript = Transcript::none();
    let client = |role: &str| {
        let mut c = ChatConfig::new(server.base_url(), format!("{role}-model"));
        c.backoff = Duration::from_millis(20);
        c.max_backoff = Duration::from_millis(50);
        c.timeout = Duration::from_secs(10);
        tweak(&mut c);
        agents::ChatClient::new(c, role, transcript.clone(), budget.clone()).unwrap()
    };
    ModelAgents {
        proposer: client("proposer"),
        critic: client("critic"),
        tool_user: client("tool_user"),
        limits: Default::default(),
        build: build_options(),
        transcript: transcript.clone(),
        budget: budget.clone(),
    }
}

fn task() -> TaskSpec {
    TaskSpec::builtin("flatten_dough").unwrap()
}

/// A valid design: the offline designer's for the task.
fn good_design() -> ToolDesign {
    agents::design(&task()).unwrap().tool
}

fn proposal(design: &ToolDesign, rationale: &str) -> String {
    json!({ "rationale": rationale, "design": design }).to_string()
}

fn verdict(v: &str, changes: &[&str]) -> String {
    json!({ "verdict": v, "changes": changes }).to_string()
}

fn good_plan() -> String {
    json!({ "actions": [
        { "kind": "move", "pos": [0.45, 0.0, 0.2], "euler": [180, 0, 0], "obj": null, "speed": null, "align": null },
        { "kind": "grasp", "pos": null, "euler": [180, 0, 0], "obj": "tool", "speed": null, "align": true },
        { "kind": "line", "pos": [0.5, 0.0, 0.05], "euler": [180, 0, 0], "obj": null, "speed": 0.02, "align": null },
        { "kind": "release", "pos": null, "euler": null, "obj": null, "speed": null, "align": null },
    ]})
    .to_string()
}

/// The five named views of the built tool, rendered for real (lavapipe without a GPU).
struct Rendered;

impl Views for Rendered {
    fn views(&self, _tool: &ToolDesign, built: &BuiltTool) -> Result<Vec<NamedPng>, String> {
        let renderer = render::Renderer::new().map_err(|e| e.to_string())?;
        let scene = render::tools::tool_scene(built);
        let views = render::render_views(&renderer, &scene, 128, 128).map_err(|e| e.to_string())?;
        views
            .into_iter()
            .map(|(v, img)| {
                Ok(NamedPng {
                    name: v.name().into(),
                    png: img.to_png().map_err(|e| e.to_string())?,
                })
            })
            .collect()
    }
}

/// Plain pictures for the tests that are not about the renders.
struct Blank;

impl Views for Blank {
    fn views(&self, _tool: &ToolDesign, _built: &BuiltTool) -> Result<Vec<NamedPng>, String> {
        let png = render::Image::filled(8, 8, render::Colour::BACKGROUND).to_png().unwrap();
        Ok(["front", "side", "top", "iso", "iso_back"]
            .iter()
            .map(|n| NamedPng { name: n.to_string(), png: png.clone() })
            .collect())
    }
}

/// The user messages' text of a request body, joined.
fn user_text(body: &Value) -> String {
    body["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["role"] == "user")
        .map(|m| match &m["content"] {
            Value::String(s) => s.clone(),
            Value::Array(parts) => {
                parts.iter().filter_map(|p| p["text"].as_str()).collect::<Vec<_>>().join("\n")
            }
            _ => String::new(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The images of a request body, decoded from their data URLs.
fn images(body: &Value) -> Vec<render::Image> {
    let mut out = Vec::new();
    for m in body["messages"].as_array().unwrap() {
        for part in m["content"].as_array().into_iter().flatten() {
            if part["type"] == "image_url" {
                let url = part["image_url"]["url"].as_str().unwrap();
                let b64 = url
                    .strip_prefix("data:image/png;base64,")
                    .unwrap_or_else(|| panic!("not a PNG data URL: {}", &url[..url.len().min(40)]));
                let bytes = base64::engine::general_purpose::STANDARD.decode(b64).unwrap();
                out.push(render::Image::from_png(&bytes).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_design_goes_through_two_critic_rounds_to_done_and_the_tool_user_plans_it() {
    let design = good_design();
    let mut wider = design.clone();
    wider.parts[0].parameters[0] *= 1.2;
    let server = Server::start(vec![
        Canned::ok(proposal(&design, "A flat plate presses the dough.")),
        Canned::ok(verdict("revise", &["Make the plate 20 % wider than the dough."])),
        Canned::ok(proposal(&wider, "A wider plate covers the dough.")),
        Canned::ok(verdict("revise", &["Keep it; move the handle to the plate's centre."])),
        Canned::ok(proposal(&wider, "The handle is centred.")),
        Canned::ok(verdict("done", &[])),
        Canned::ok(good_plan()),
    ]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("transcript.jsonl");
    let mut a = agents(&server, |_| {}, Budget::unlimited());
    a.transcript = Transcript::append(&path).unwrap();
    for c in [&mut a.proposer, &mut a.critic, &mut a.tool_user] {
        *c = agents::ChatClient::new(
            c.config.clone(),
            c.role.clone(),
            a.transcript.clone(),
            a.budget.clone(),
        )
        .unwrap();
    }

    let task = task();
    let designed = a.design(&task, &NoMeshSource, &Rendered).unwrap();
    assert!(designed.accepted);
    assert_eq!(designed.rounds.len(), 3);
    assert_eq!(designed.tool, wider);
    assert_eq!(designed.rationale, "The handle is centred.");
    assert!(matches!(&designed.rounds[0].verdict, Verdict::Revise(c) if c[0].contains("20 %")));
    assert_eq!(designed.rounds[2].verdict, Verdict::Done);

    let placed = PlacedTool::of(&designed.built, &designed.grasp, &designed.tool.placement);
    let plan = a.plan(&task, &placed, None).unwrap();
    assert_eq!(plan.len(), 4);
    assert!(matches!(&plan[1], sim::Action::Grasp { obj, align: true, .. } if obj == "tool"));
    assert!(matches!(plan[2], sim::Action::Line { speed, .. } if speed == 0.02));

    let seen = server.requests();
    assert_eq!(seen.len(), 7);
    // Each role speaks to its own model, with a strict schema.
    let models: Vec<&str> = seen.iter().map(|r| r.body["model"].as_str().unwrap()).collect();
    assert_eq!(models[..3], ["proposer-model", "critic-model", "proposer-model"]);
    assert_eq!(models[6], "tool_user-model");
    assert_eq!(seen[0].body["response_format"]["type"], "json_schema");
    assert_eq!(seen[0].body["response_format"]["json_schema"]["strict"], true);
    // The proposer sees the task's scene as data; its second request carries the critic's
    // changes and its own first design.
    assert!(user_text(&seen[0].body).contains("\"dough\""), "{}", user_text(&seen[0].body));
    let second = user_text(&seen[2].body);
    assert!(second.contains("20 % wider"), "{second}");
    assert!(seen[2].body["messages"].as_array().unwrap().iter().any(|m| m["role"] == "assistant"));
    // The critic gets the five renders as PNG data URLs, of the size rendered, not blank.
    for critic in [&seen[1], &seen[3], &seen[5]] {
        let pictures = images(&critic.body);
        assert_eq!(pictures.len(), 5);
        for p in &pictures {
            assert_eq!((p.width, p.height), (128, 128));
            let corner = p.rgb(0, 0);
            let centre_differs = (0..128).any(|x| (0..128).any(|y| p.rgb(x, y) != corner));
            assert!(centre_differs, "a render is one flat colour");
        }
        assert!(user_text(&critic.body).contains("View 'iso'"));
    }
    // No key configured: no Authorization header (Ollama and llama.cpp need none).
    assert!(seen.iter().all(|r| r.authorization.is_none()));

    // The transcript has every request and reply, in order.
    let lines: Vec<Value> = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let kinds: Vec<&str> = lines
        .iter()
        .filter(|l| l["kind"] == "request" || l["kind"] == "reply")
        .map(|l| l["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds.len(), 14);
    assert!(kinds.chunks(2).all(|c| c == ["request", "reply"]));
    assert!(lines.iter().any(|l| l["kind"] == "note" && l["what"] == "verdict"));
    // Each call's tokens and cost are recorded, with the job's running total.
    let usage: Vec<&Value> = lines.iter().filter(|l| l["what"] == "usage").collect();
    assert_eq!(usage.len(), 7);
    assert_eq!(usage[6]["detail"]["usage"]["completion_tokens"], 50);
    assert_eq!(usage[6]["detail"]["spent"]["calls"], 7);
    // Usage is counted for the budget.
    let spent = a.budget.spent();
    assert_eq!(spent.calls, 7);
    assert_eq!(spent.prompt_tokens, 7 * 100);
}

#[test]
fn a_reply_that_is_not_json_is_sent_back_and_repaired() {
    let design = good_design();
    let server = Server::start(vec![
        Canned::ok("Sure! I would use a flat plate with a handle on top.".into()),
        Canned::ok(format!("```json\n{}\n```", proposal(&design, "A plate."))),
        Canned::ok(verdict("done", &[])),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let designed = a.design(&task(), &NoMeshSource, &Blank).unwrap();
    assert_eq!(designed.rounds[0].repairs, 1);
    assert_eq!(designed.tool, design);
    let repair = user_text(&server.requests()[1].body);
    assert!(repair.contains("not JSON"), "{repair}");
}

#[test]
fn a_design_that_breaks_the_rules_goes_back_with_the_field_and_the_rule() {
    let design = good_design();
    let mut bad = serde_json::to_value(&design).unwrap();
    bad["parts"][0]["parameters"] = json!([0.1]);
    bad["parts"][0]["colour"] = json!("red");
    let server = Server::start(vec![
        Canned::ok(json!({ "rationale": "A plate.", "design": bad }).to_string()),
        Canned::ok(proposal(&design, "A plate.")),
        Canned::ok(verdict("done", &[])),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let designed = a.design(&task(), &NoMeshSource, &Blank).unwrap();
    assert_eq!(designed.rounds[0].repairs, 1);
    let repair = user_text(&server.requests()[1].body);
    assert!(repair.contains("design.parts[0]"), "{repair}");
    assert!(repair.contains("colour"), "{repair}");
}

#[test]
fn a_design_in_pieces_goes_back_and_repairs_run_out_with_the_last_reasons() {
    let mut apart = good_design();
    // The handle moved a metre off the plate: the tool is two pieces.
    let root = apart.assembly.root.clone();
    apart.assembly.root = tool::Node::Union(vec![
        tool::Node::Ref(apart.parts[0].name.clone()),
        tool::Node::Move {
            offset: [1.0, 0.0, 0.0],
            of: Box::new(tool::Node::Ref(apart.parts[1].name.clone())),
        },
    ]);
    assert_ne!(apart.assembly.root, root);
    let replies = (0..4).map(|_| Canned::ok(proposal(&apart, "Two pieces."))).collect();
    let server = Server::start(replies);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let err = a.design(&task(), &NoMeshSource, &Blank).unwrap_err();
    match &err {
        AgentError::Invalid { role, repairs, errors } => {
            assert_eq!(role, "proposer");
            assert_eq!(*repairs, 3);
            assert!(errors.contains("separate pieces"), "{errors}");
        }
        other => panic!("expected Invalid, got {other}"),
    }
    assert_eq!(server.requests().len(), 4);
}

#[test]
fn a_reply_cut_off_by_the_token_limit_is_never_parsed_and_is_asked_again_shorter() {
    let design = good_design();
    let whole = proposal(&design, "A plate.");
    let server = Server::start(vec![
        Canned::json(completion(&whole[..whole.len() / 2], "length")),
        Canned::ok(whole.clone()),
        Canned::ok(verdict("done", &[])),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let designed = a.design(&task(), &NoMeshSource, &Blank).unwrap();
    assert_eq!(designed.rounds[0].repairs, 1);
    let again = user_text(&server.requests()[1].body);
    assert!(again.contains("cut off"), "{again}");

    // At the chat level, a cut-off reply is an error carrying what came.
    let server = Server::start(vec![Canned::json(completion("{\"rationale\": \"A pl", "length"))]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert!(matches!(&err, ChatError::CutOff { partial, .. } if partial.starts_with("{\"rat")));
    assert!(err.to_string().contains("finish_reason length"), "{err}");
}

#[test]
fn a_429_waits_as_long_as_retry_after_says_then_succeeds() {
    let server = Server::start(vec![
        Canned::status(
            429,
            json!({"error": {"message": "Rate limit reached", "code": "rate_limit_exceeded"}}),
        )
        .header("retry-after", "1"),
        Canned::ok("{\"ok\": true}".into()),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let reply = a.proposer.complete(&[Message::user("hi")], None).unwrap();
    assert_eq!(reply.attempts, 2);
    let seen = server.requests();
    let gap = seen[1].at - seen[0].at;
    // The backoff alone is at most 50 ms here: the second request came after the server's 1 s.
    assert!(gap >= Duration::from_millis(950), "{gap:?}");

    // A wait longer than the client allows is a clear error, not a long sleep.
    let server = Server::start(vec![
        Canned::status(429, json!({"error": {"message": "slow down"}}))
            .header("retry-after", "3600"),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert!(err.to_string().contains("asks to wait 3600 s"), "{err}");

    // Quota spent is not worth waiting for.
    let server = Server::start(vec![Canned::status(
        429,
        json!({"error": {"message": "You exceeded your current quota", "code": "insufficient_quota"}}),
    )]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert!(matches!(err, ChatError::Rejected { status: 429, .. }), "{err}");
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn a_500_is_retried_and_the_retries_run_out_with_the_last_error() {
    let server = Server::start(vec![
        Canned::status(500, json!({"error": {"message": "The server had an error"}})),
        Canned::status(503, json!({"error": "Service Unavailable"})),
        Canned::ok("{\"ok\": true}".into()),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let reply = a.proposer.complete(&[Message::user("hi")], None).unwrap();
    assert_eq!(reply.attempts, 3);
    assert_eq!(reply.content, "{\"ok\": true}");

    let server = Server::start(
        (0..3).map(|_| Canned::status(502, json!({"error": "bad gateway"}))).collect(),
    );
    let a = agents(&server, |c| c.retries = 2, Budget::unlimited());
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert_eq!(err, ChatError::GaveUp { attempts: 3, last: "HTTP 502: bad gateway".into() });
}

#[test]
fn a_request_that_times_out_is_retried_then_given_up_with_the_timeout_named() {
    let server = Server::start(vec![
        Canned::ok("{\"late\": true}".into()).after(Duration::from_secs(3)),
        Canned::ok("{\"ok\": true}".into()),
    ]);
    let a = agents(&server, |c| c.timeout = Duration::from_millis(400), Budget::unlimited());
    let reply = a.proposer.complete(&[Message::user("hi")], None).unwrap();
    assert_eq!((reply.attempts, reply.content.as_str()), (2, "{\"ok\": true}"));

    let server = Server::start(
        (0..2).map(|_| Canned::ok("{}".into()).after(Duration::from_secs(3))).collect(),
    );
    let a = agents(
        &server,
        |c| {
            c.timeout = Duration::from_millis(300);
            c.retries = 1;
        },
        Budget::unlimited(),
    );
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert!(matches!(err, ChatError::GaveUp { attempts: 2, .. }), "{err}");
    assert!(err.to_string().contains("no reply within 0.3 s"), "{err}");
}

#[test]
fn the_budget_stops_the_loop_once_spent() {
    let design = good_design();
    let server = Server::start(vec![
        Canned::json(completion_with_usage(&proposal(&design, "A plate."), 900, 300)),
        Canned::ok(verdict("done", &[])),
    ]);
    let budget = Budget::new(None, Some(1000));
    let a = agents(&server, |_| {}, budget.clone());
    let err = a.design(&task(), &NoMeshSource, &Blank).unwrap_err();
    match &err {
        AgentError::Chat { role, error: ChatError::BudgetSpent(why) } => {
            assert_eq!(role, "critic");
            assert!(why.contains("1200 tokens used of 1000"), "{why}");
        }
        other => panic!("expected the budget to stop it, got {other}"),
    }
    assert_eq!(server.requests().len(), 1);

    // In dollars, from the configured price.
    let server = Server::start(vec![Canned::json(completion_with_usage("{}", 1_000_000, 0))]);
    let a = agents(
        &server,
        |c| c.price = agents::chat::Price { input: 2.5, output: 10.0 },
        Budget::new(Some(2.0), None),
    );
    let reply = a.proposer.complete(&[Message::user("hi")], None).unwrap();
    assert_eq!(reply.cost, 2.5);
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert!(err.to_string().contains("$2.5000 spent of $2.0000"), "{err}");
}

fn completion_with_usage(content: &str, prompt: u64, completion_tokens: u64) -> Value {
    let mut c = completion(content, "stop");
    c["usage"] = json!({ "prompt_tokens": prompt, "completion_tokens": completion_tokens, "total_tokens": prompt + completion_tokens });
    c
}

#[test]
fn refused_fields_are_dropped_or_replaced_as_the_server_says() {
    let server = Server::start(vec![
        Canned::status(
            400,
            json!({"error": {"message": "Unsupported parameter: 'max_tokens' is not supported with this model. Use 'max_completion_tokens' instead.", "code": "unsupported_parameter"}}),
        ),
        Canned::status(
            400,
            json!({"error": {"message": "response_format json_schema is not supported by this server"}}),
        ),
        Canned::ok("Here it is: {\"verdict\": \"done\", \"changes\": []}".into()),
        Canned::ok("{\"verdict\": \"done\", \"changes\": []}".into()),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let schema =
        agents::chat::Schema { name: "critique".into(), schema: agents::model::verdict_schema() };
    let (value, reply) = a.critic.complete_json(&[Message::user("judge")], &schema).unwrap();
    assert_eq!(value["verdict"], "done");
    assert_eq!(reply.attempts, 1);
    assert!(a.critic.uses_json_object());
    let seen = server.requests();
    assert!(seen[0].body.get("max_tokens").is_some());
    assert!(seen[1].body.get("max_tokens").is_none());
    assert_eq!(seen[1].body["max_completion_tokens"], 8192);
    assert_eq!(seen[2].body["response_format"]["type"], "json_object");
    let system = seen[2].body["messages"][0]["content"].as_str().unwrap();
    assert!(system.contains("\"verdict\""), "the schema is in the prompt: {system}");
    // What was learnt is kept for the next call.
    a.critic.complete(&[Message::user("again")], Some(&schema)).unwrap();
    assert_eq!(server.requests()[3].body["response_format"]["type"], "json_object");
}

#[test]
fn a_bad_key_is_a_clear_error_and_a_key_is_sent_as_a_bearer_token() {
    let server = Server::start(vec![Canned::status(
        401,
        json!({"error": {"message": "Incorrect API key provided", "code": "invalid_api_key"}}),
    )]);
    let a = agents(&server, |c| c.api_key = Some("sk-test".into()), Budget::unlimited());
    let err = a.proposer.complete(&[Message::user("hi")], None).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the server refused the API key (HTTP 401): Incorrect API key provided (invalid_api_key)"
    );
    let seen = server.requests();
    assert_eq!(seen.len(), 1);
    assert_eq!(seen[0].authorization.as_deref(), Some("Bearer sk-test"));
}

#[test]
fn a_plan_that_grasps_what_is_not_there_is_sent_back_naming_the_action() {
    let bad = json!({ "actions": [
        { "kind": "grasp", "pos": null, "euler": [180, 0, 0], "obj": "spatula", "speed": null, "align": null },
        { "kind": "move", "pos": [0.4, 0.0, 3.0], "euler": [180, 0, 0], "obj": null, "speed": null, "align": null },
        { "kind": "jump", "pos": null, "euler": null, "obj": null, "speed": null, "align": null },
    ]});
    let server = Server::start(vec![Canned::ok(bad.to_string()), Canned::ok(good_plan())]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    let task = task();
    let built = tool::build(&good_design(), &NoMeshSource, &build_options()).unwrap();
    let d = good_design();
    let placed = PlacedTool::of(&built, &agents::grasp_hint(&d).unwrap(), &d.placement);
    let plan = a.plan(&task, &placed, None).unwrap();
    assert_eq!(plan.len(), 4);
    let repair = user_text(&server.requests()[1].body);
    assert!(repair.contains("actions[0].obj: 'spatula' is not an object in the scene"), "{repair}");
    assert!(repair.contains("(known: tool)"), "{repair}");
    assert!(repair.contains("actions[1].pos"), "{repair}");
    assert!(repair.contains("actions[2].kind"), "{repair}");
    // The tool user was told where the tool stands.
    let brief = user_text(&server.requests()[0].body);
    assert!(brief.contains("handle_axis"), "{brief}");
}

#[test]
fn a_design_with_a_mesh_part_is_built_from_the_text_to_3d_source() {
    let mut design = good_design();
    // The plate becomes a generated mesh of the same box.
    let plate = design.parts.iter_mut().find(|p| !p.is_graspable).unwrap();
    let size = plate.parameters.clone();
    plate.geom = tool::Geom::Mesh;
    plate.prompt = "a flat pressing plate".into();
    plate.parameters = size.clone();
    let server = Server::start(vec![
        Canned::ok(proposal(&design, "A generated plate.")),
        Canned::ok(verdict("done", &[])),
    ]);
    let a = agents(&server, |_| {}, Budget::unlimited());
    // Without a source the mesh part cannot be built, and the model is told why.
    let server_without = Server::start(vec![
        Canned::ok(proposal(&design, "A generated plate.")),
        Canned::ok(proposal(&good_design(), "A plate.")),
        Canned::ok(verdict("done", &[])),
    ]);
    let b = agents(&server_without, |_| {}, Budget::unlimited());
    let fallback = b.design(&task(), &NoMeshSource, &Blank).unwrap();
    assert_eq!(fallback.rounds[0].repairs, 1);
    let repair = user_text(&server_without.requests()[1].body);
    assert!(repair.contains("no text-to-3D source"), "{repair}");

    let shapes = agents::shapes::OfflineShapes::default();
    let designed = a.design(&task(), &shapes, &Blank).unwrap();
    assert_eq!(designed.tool, design);
    let choices = shapes.choices();
    assert_eq!(choices[0].shape, agents::shapes::Shape::Plate);
    let b = designed.built.report.aabb.extents();
    assert!(b.x >= size[0] - 1e-3 && b.y >= size[1] - 1e-3, "{b} holds the {size:?} plate");
}

/// The plan schema the tool user is given and the checker its plans go through agree on
/// every kind: a field the kind's branch makes non-null is refused when null, naming it,
/// and an action with every nullable field null passes.
#[test]
fn the_plan_schema_says_per_kind_what_the_checker_requires() {
    use agents::model::{check_plan, plan_schema};
    let schema = plan_schema();
    let branches = schema["properties"]["actions"]["items"]["anyOf"].as_array().unwrap();
    let names: std::collections::BTreeSet<String> = ["tool".to_string()].into();
    let valid = |field: &str| match field {
        "pos" => json!([0.45, 0.0, 0.2]),
        "euler" => json!([180, 0, 0]),
        "obj" => json!("tool"),
        "speed" => json!(0.05),
        "align" => json!(true),
        other => panic!("no value for {other}"),
    };
    let mut kinds = Vec::new();
    for branch in branches {
        let props = branch["properties"].as_object().unwrap();
        let kind = props["kind"]["enum"][0].as_str().unwrap().to_string();
        let required: Vec<&str> =
            branch["required"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
        assert_eq!(required.len(), props.len(), "{kind}: strict output lists every field");
        let nullable = |field: &str| {
            props[field]["type"].as_array().is_some_and(|t| t.contains(&json!("null")))
        };
        let needed: Vec<&str> =
            props.keys().map(String::as_str).filter(|f| *f != "kind" && !nullable(f)).collect();
        // The least the schema allows: the needed fields, every other one null.
        let least = |skip: Option<&str>| {
            let mut a = serde_json::Map::new();
            a.insert("kind".into(), json!(kind));
            for f in props.keys().filter(|f| *f != "kind") {
                let v = if needed.contains(&f.as_str()) && Some(f.as_str()) != skip {
                    valid(f)
                } else {
                    Value::Null
                };
                a.insert(f.clone(), v);
            }
            json!({ "actions": [Value::Object(a)] })
        };
        let plan = check_plan(&least(None), &names);
        assert!(plan.is_ok(), "{kind}: the schema's least action is refused: {plan:?}");
        for field in &needed {
            let problems = check_plan(&least(Some(field)), &names).unwrap_err();
            assert!(
                problems.iter().any(|p| p.starts_with(&format!("actions[0].{field}"))),
                "{kind} without {field}: {problems:?}"
            );
        }
        kinds.push((kind, needed.join(",")));
    }
    assert_eq!(
        kinds,
        [
            ("move".to_string(), "euler,pos".to_string()),
            ("line".into(), "euler,pos".into()),
            ("grasp".into(), "euler,obj".into()),
            ("release".into(), String::new()),
        ]
    );
}
