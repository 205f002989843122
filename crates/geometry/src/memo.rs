//! A small process-wide memo for deterministic, costly builds that a search repeats a
//! thousand times (a task's assets, a mesh's convex decomposition): keyed, bounded, oldest
//! out first. What it hands back is the same bits a fresh build makes, since it only keeps
//! what deterministic functions returned.

use std::sync::{Arc, Mutex};

/// At most `kept` values, by key.
#[derive(Debug)]
pub struct Memo<K, V> {
    kept: usize,
    entries: Mutex<Vec<(K, Arc<V>)>>,
}

impl<K: PartialEq, V> Memo<K, V> {
    pub const fn new(kept: usize) -> Memo<K, V> {
        Memo { kept, entries: Mutex::new(Vec::new()) }
    }

    fn find(entries: &[(K, Arc<V>)], key: &K) -> Option<Arc<V>> {
        entries.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone())
    }

    /// The value kept for `key`, or `make`'s, kept. `make` runs outside the lock: two
    /// threads may both make it, and both get the same value; an error is not kept.
    pub fn get_or_try<E>(&self, key: K, make: impl FnOnce() -> Result<V, E>) -> Result<Arc<V>, E> {
        let lock = || self.entries.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(found) = Memo::find(&lock(), &key) {
            return Ok(found);
        }
        let made = Arc::new(make()?);
        let mut entries = lock();
        if let Some(found) = Memo::find(&entries, &key) {
            return Ok(found);
        }
        if entries.len() >= self.kept.max(1) {
            entries.remove(0);
        }
        entries.push((key, made.clone()));
        Ok(made)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_is_made_once_errors_are_not_kept_and_the_oldest_goes_first() {
        let memo: Memo<u32, String> = Memo::new(2);
        let mut made = 0;
        let mut get = |k: u32| {
            memo.get_or_try(k, || {
                made += 1;
                Ok::<_, ()>(k.to_string())
            })
            .unwrap()
        };
        let a = get(1);
        assert!(Arc::ptr_eq(&a, &get(1)));
        get(2);
        get(3); // 1 goes
        get(1);
        assert_eq!(made, 4);
        assert_eq!(memo.get_or_try(9, || Err::<String, _>("no")), Err("no"));
        assert_eq!(memo.get_or_try(9, || Ok::<_, ()>("yes".into())).unwrap().as_str(), "yes");
    }
}
