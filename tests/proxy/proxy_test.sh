#!/usr/bin/env bash
# docker/nginx/hardline.conf as shipped (its three marked values replaced) in front of a real
# `hardline serve`: TLS, a still, an upload streamed through, a WebSocket session with the
# browser's Origin, a foreign Origin and a foreign Host refused, and the token lockout's 429
# passed through. Exit 77 (skipped) where nginx, openssl, curl or python3 is missing.
# usage: proxy_test.sh HARDLINE_BINARY NGINX_CONF WS_CLIENT_PY
set -euo pipefail
HARDLINE="$1" CONF="$2" WS="$3"
NGINX="$(command -v nginx || echo /usr/sbin/nginx)"
for tool in "$NGINX" openssl curl python3; do
  command -v "$tool" >/dev/null || { echo "skipped: $tool is not installed (scripts/install-deps.sh --test)"; exit 77; }
done

work="$(mktemp -d)"
chmod 711 "$work"  # nginx's workers (nobody, when run as root) create their temp folders in it
hl_pid="" nginx_pid=""
cleanup() {
  [ -n "$nginx_pid" ] && kill "$nginx_pid" 2>/dev/null || true
  [ -n "$hl_pid" ] && kill "$hl_pid" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; [ -f "$work/error.log" ] && tail -5 "$work/error.log"; exit 1; }

openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=hardline.test \
  -keyout "$work/key.pem" -out "$work/cert.pem" 2>/dev/null
token="$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')"
echo "$token" > "$work/token"

"$HARDLINE" serve --listen 127.0.0.1:0 --token-file "$work/token" --public-host hardline.test \
  --trusted-proxy 127.0.0.1 --threads 2 --no-feature-cache --quiet > "$work/hardline.out" &
hl_pid=$!
for _ in $(seq 100); do grep -q "^listening on" "$work/hardline.out" 2>/dev/null && break; sleep 0.1; done
upstream_port="$(sed -n 's/^listening on .*:\([0-9]*\)$/\1/p' "$work/hardline.out")"
[ -n "$upstream_port" ] || fail "hardline did not start"
proxy_port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"

sed -e "s/server 127.0.0.1:8080;/server 127.0.0.1:$upstream_port;/" \
    -e "s/listen 443 ssl;/listen 127.0.0.1:$proxy_port ssl;/" \
    -e "s|/etc/ssl/hardline/fullchain.pem|$work/cert.pem|" \
    -e "s|/etc/ssl/hardline/privkey.pem|$work/key.pem|" \
    -e "s/hardline.example.org/hardline.test/" "$CONF" > "$work/hardline.conf"
for value in "127.0.0.1:$upstream_port" "127.0.0.1:$proxy_port ssl" "$work/cert.pem" "$work/key.pem" "server_name hardline.test"; do
  grep -qF "$value" "$work/hardline.conf" || fail "the shipped config no longer has the line for $value"
done
cat > "$work/nginx.conf" <<EOF
worker_processes 1;
pid $work/nginx.pid;
error_log $work/error.log;
daemon off;
events {}
http {
  access_log off;
  client_body_temp_path $work/body;
  proxy_temp_path $work/proxy;
  fastcgi_temp_path $work/fastcgi;
  uwsgi_temp_path $work/uwsgi;
  scgi_temp_path $work/scgi;
  include $work/hardline.conf;
}
EOF
"$NGINX" -e "$work/error.log" -p "$work" -c "$work/nginx.conf" &
nginx_pid=$!

base="https://hardline.test:$proxy_port"
curl_() { curl -sk --max-time 30 --resolve "hardline.test:$proxy_port:127.0.0.1" "$@"; }
for _ in $(seq 100); do [ "$(curl_ -o /dev/null -w '%{http_code}' "$base/healthz" || true)" = 200 ] && break; sleep 0.1; done
[ "$(curl_ -o /dev/null -w '%{http_code}' "$base/healthz")" = 200 ] || fail "no /healthz through the proxy"
auth=(-H "Authorization: Bearer $token")
for _ in $(seq 300); do curl_ "${auth[@]}" "$base/api/scenes" | grep -q '"name":"builtin:default"[^}]*"state":"ready"' && break; sleep 0.2; done

got="$(curl_ "${auth[@]}" -o "$work/still.jpg" -w '%{http_code} %{content_type}' -H 'Content-Type: application/json' \
  --data '{"scene":"builtin:default","width":64,"height":48,"format":"jpeg"}' "$base/api/render")"
[ "$got" = "200 image/jpeg" ] || fail "a still through the proxy: $got"
echo "still through the proxy: $(stat -c %s "$work/still.jpg") bytes"

# An upload of 24 MiB streams through (the proxy buffers none of it).
{ printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n'
  head -c $((24 << 20)) /dev/zero | tr '\0' '#' | fold -w 1023 | sed 's/^/# /'; } > "$work/big.obj"
got="$(curl_ "${auth[@]}" -o /dev/null -w '%{http_code}' -H 'Content-Type: application/octet-stream' \
  --data-binary "@$work/big.obj" "$base/api/scenes?name=big&format=obj")"
[ "$got" = 202 ] || fail "an upload through the proxy: $got"
for _ in $(seq 300); do curl_ "${auth[@]}" "$base/api/scenes" | grep -q '"name":"big"[^}]*"state":"ready"' && break; sleep 0.2; done
curl_ "${auth[@]}" "$base/api/scenes" | grep -q '"name":"big"[^}]*"state":"ready"' || fail "the upload did not load"
echo "upload of $(stat -c %s "$work/big.obj") bytes through the proxy: ready"

python3 "$WS" "$proxy_port" hardline.test "$base" "$token" 101 || fail "a session through the proxy"
python3 "$WS" "$proxy_port" hardline.test "https://evil.example" "$token" 403 || fail "a foreign Origin was not refused"
got="$(curl -sk --max-time 30 --resolve "evil.example:$proxy_port:127.0.0.1" -o /dev/null -w '%{http_code}' \
  "${auth[@]}" "https://evil.example:$proxy_port/api/scenes")"
[ "$got" = 403 ] || fail "a foreign Host (DNS rebinding) was not refused: $got"

for _ in $(seq 10); do curl_ -o /dev/null -H "Authorization: Bearer wrong-$token" "$base/api/scenes"; done
got="$(curl_ -D - -o /dev/null "${auth[@]}" "$base/api/scenes" | tr -d '\r' | grep -iE '^(HTTP|retry-after)' | tr '\n' ' ')"
case "$got" in
  "HTTP/1.1 429 "*"Retry-After: "*) ;;
  *) fail "ten wrong tokens through the proxy did not lock that client out: $got" ;;
esac
echo "proxy: TLS, still, upload, session, Origin, Host and lockout checks passed"
