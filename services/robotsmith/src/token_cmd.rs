//! `robotsmith token`: make, list and revoke the REST API's bearer tokens in the store. A
//! new token's secret is printed once; the store keeps only its hash.

use anyhow::Context;
use store::Tokens;

#[derive(Debug, clap::Subcommand)]
pub enum TokenCommand {
    /// Make a token and print its secret (shown this once).
    Create {
        /// Who or what the token is for (unique).
        #[arg(long)]
        name: String,
        /// An admin token sees every job; others see their own.
        #[arg(long)]
        admin: bool,
        /// Requests a minute the token may make (bursts of ten seconds' worth).
        #[arg(long, default_value_t = 600)]
        rate_per_minute: u32,
        #[command(flatten)]
        db: DatabaseArg,
    },
    /// List the tokens (never their secrets).
    List {
        #[command(flatten)]
        db: DatabaseArg,
    },
    /// Revoke a token by name; it stops working within seconds.
    Revoke {
        #[arg(long)]
        name: String,
        #[command(flatten)]
        db: DatabaseArg,
    },
}

#[derive(Debug, clap::Args)]
pub struct DatabaseArg {
    /// `sqlite:PATH` or `postgres://...` (default: $ROBOTSMITH_DATABASE_URL, else
    /// sqlite:robotsmith.db).
    #[arg(long, env = "ROBOTSMITH_DATABASE_URL", default_value = "sqlite:robotsmith.db")]
    pub database_url: String,
}

async fn open(db: &DatabaseArg) -> anyhow::Result<store::Store> {
    store::Store::connect(&db.database_url)
        .await
        .with_context(|| format!("failed to open the store at {}", db.database_url))
}

pub fn token(command: &TokenCommand) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    runtime.block_on(async {
        match command {
            TokenCommand::Create { name, admin, rate_per_minute, db } => {
                let store = open(db).await?;
                let (row, secret) = api::create_token(&store, name, *admin, *rate_per_minute)
                    .await
                    .with_context(|| format!("failed to make the token '{name}'"))?;
                eprintln!(
                    "token '{}' (id {}, {}, {} requests a minute): keep the secret below, it is not shown again",
                    row.name,
                    row.id,
                    if row.admin { "admin" } else { "sees its own jobs" },
                    row.rate_per_minute
                );
                println!("{secret}");
                store.close().await;
            }
            TokenCommand::List { db } => {
                let store = open(db).await?;
                println!("{:>4}  {:<24} {:<6} {:>8}  state", "id", "name", "admin", "per min");
                for t in store.tokens().await? {
                    println!(
                        "{:>4}  {:<24} {:<6} {:>8}  {}",
                        t.id,
                        t.name,
                        t.admin,
                        t.rate_per_minute,
                        if t.revoked { "revoked" } else { "live" }
                    );
                }
                store.close().await;
            }
            TokenCommand::Revoke { name, db } => {
                let store = open(db).await?;
                let revoked = store.revoke_token(name).await?;
                store.close().await;
                anyhow::ensure!(revoked, "no live token named '{name}'");
                println!("token '{name}' revoked");
            }
        }
        Ok(())
    })
}
