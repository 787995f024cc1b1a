# Shared by the phev_study test scripts (sourced): waits until process $1 has stopped itself
# (a test hook's STOP), polling every $3 s up to $2 times; true when it has.
wait_stopped() {
  local pid="$1" tries="$2" pause="$3"
  for _ in $(seq "$tries"); do
    [ "$(ps -o stat= -p "$pid" 2>/dev/null | cut -c1)" = T ] && return 0
    sleep "$pause"
  done
  [ "$(ps -o stat= -p "$pid" 2>/dev/null | cut -c1)" = T ]
}
