//! Local stand-ins for the services tests cannot reach: scripted servers on 127.0.0.1 that
//! speak the real protocols over real HTTP, failures included. Used only as a
//! dev-dependency.

pub mod meshy;
pub mod openai;

pub use meshy::{CreateError, MeshyServer, Outcome, box_obj};
pub use openai::{Canned, Seen, Server, completion};

/// Serve `app` on 127.0.0.1 at a free port from a thread of its own (with its own runtime,
/// so blocking clients in the test thread can call it); where it listens.
#[allow(clippy::unwrap_used)] // a harness that cannot listen is a failed test
pub(crate) fn serve(app: axum::Router) -> std::net::SocketAddr {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
            tx.send(listener.local_addr().unwrap()).unwrap();
            axum::serve(listener, app).await.unwrap();
        });
    });
    rx.recv().unwrap()
}
